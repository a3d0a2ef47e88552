/* Routes alsa-lib's own error messages into mathdance's log instead of stderr.
 *
 * alsa-lib prints "ALSA lib conf.c:…" lines straight to stderr whenever a device lookup
 * fails (no sound card, an unknown PCM). Its error handler is a C variadic function, which
 * stable Rust cannot define, so this file formats the message and hands the finished text
 * to a Rust function (`mathdance_alsa_message`, in src/audio/alsa_log.rs), which logs it
 * through `tracing`. Written for mathdance. */
#include <stdarg.h>
#include <stdio.h>
#include <alsa/asoundlib.h>

void mathdance_alsa_message(const char *file, int line, const char *function, int err,
                            const char *message);

static void mathdance_alsa_handler(const char *file, int line, const char *function,
                                   int err, const char *fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  vsnprintf(buf, sizeof buf, fmt ? fmt : "", args);
  va_end(args);
  mathdance_alsa_message(file ? file : "?", line, function ? function : "?", err, buf);
}

int mathdance_alsa_route_errors(void) {
  return snd_lib_error_set_handler(mathdance_alsa_handler);
}
