#!/usr/bin/env python3
"""Show-path beat alignment on annotated recordings (issue 19).

usage: show_bas.py ANN_DIR RUNS_DIR [--offsets]
For every RUNS_DIR/<stem>/telemetry.csv (from `replay` or `live` with --fast --bus sim),
BAS of the simulated servos' present positions (resampled to 30 fps from t = 0) on the
human beats ANN_DIR/<stem>.beats, and on the grid shifted by half of each inter-beat
interval. A file passes when BAS >= 0.30 and >= 0.10 above the shifted grid. A port of
mathdance's evaluation::metrics::bas (Bailando's BAS: mean channel speed, Gaussian
sigma 5 frames truncated at 4 sigma with reflected edges, strict local minima, kernel
sigma 3 frames). At and above HALF_TIME_BPM (the beat lock's half-time threshold,
`half_time_frames` 13 at 30 fps) a file also passes when the dance lands on every other
beat and not on the rest (issue 19: "dancing half time is fine if the motion lands on
the beats it takes"): BAS on the better half of the annotated beats (even or odd) >= 0.30
and >= 0.10 above both the beats it skips and that half shifted by half a beat. Both
verdicts are printed (`full` / `half`); `pass` is either. --offsets also scores every
file on the human grid moved by -300..+300 ms and prints the mean BAS per offset and
the median of each file's best: where the servos' accents sit against the beats (a
systematic offset is a latency the show path mis-compensates). Pure Python."""
import glob, json, math, os, statistics, sys

def read_tel(path):
    t, pos = [], []
    with open(path) as f:
        head = f.readline().strip().split(',')
        idx = [i for i, h in enumerate(head) if h.startswith('pos:')]
        for line in f:
            v = line.strip().split(',')
            try:
                row = [float(v[i]) for i in idx]
                tt = float(v[0])
            except (ValueError, IndexError):
                continue
            if all(math.isfinite(x) for x in row):
                t.append(tt); pos.append(row)
    return t, pos

def resample(t, pos, fps=30.0):
    out, j, x = [], 0, 0.0
    while t and x <= t[-1]:
        while j + 1 < len(t) and t[j + 1] <= x:
            j += 1
        a, b = j, min(j + 1, len(t) - 1)
        w = 0.0 if t[b] <= t[a] else min(max((x - t[a]) / (t[b] - t[a]), 0.0), 1.0)
        out.append([pa + (pb - pa) * w for pa, pb in zip(pos[a], pos[b])])
        x += 1.0 / fps
    return out

def smooth(x, sigma=5.0):
    r = int(4 * sigma + 0.5)
    k = [math.exp(-0.5 * (i / sigma) ** 2) for i in range(-r, r + 1)]
    s = sum(k); k = [v / s for v in k]
    n = len(x)
    def at(i):  # scipy 'reflect': d c b a | a b c d | d c b a
        while i < 0 or i >= n:
            i = -i - 1 if i < 0 else 2 * n - i - 1
        return x[i]
    return [sum(k[j + r] * at(i + j) for j in range(-r, r + 1)) for i in range(n)]

def bas(frames, beats_s, fps=30.0):
    speed = [sum(abs(b - a) for a, b in zip(f0, f1)) / len(f0) for f0, f1 in zip(frames, frames[1:])]
    sm = smooth(speed)
    mins = [i for i in range(1, len(sm) - 1) if sm[i] < sm[i - 1] and sm[i] < sm[i + 1]]
    music = [round(b * fps) for b in beats_s if 0 <= round(b * fps) < len(speed)]
    if not music:
        return None
    tot = 0.0
    for b in music:
        d2 = min(((m - b) ** 2 for m in mins), default=math.inf)
        tot += math.exp(-d2 / 18.0)
    return tot / len(music)

HALF_TIME_BPM = 30.0 * 60.0 / 13.0

def passes(on, off):
    return on >= 0.30 and on - off >= 0.10

def half_time(frames, beats, mids):
    """(on, off) for the half of `beats` the dance takes: the better of the even and odd
    beats, against the larger of the skipped half and the taken half moved half a beat
    (`mids`: the midpoints between consecutive beats)."""
    halves = [beats[0::2], beats[1::2]]
    scores = [bas(frames, h) for h in halves]
    if any(s is None for s in scores):
        return None
    k = 0 if scores[0] >= scores[1] else 1
    shifted = mids[k::2]
    off = max(scores[1 - k], bas(frames, shifted) or 0.0)
    return scores[k], off

OFFSETS_S = [k * 0.025 for k in range(-12, 13)]

def main(ann_dir, runs_dir, offsets=False):
    rows = []
    scan = {o: [] for o in OFFSETS_S}
    best = []
    for tel in sorted(glob.glob(os.path.join(runs_dir, '*', 'telemetry.csv'))):
        stem = os.path.basename(os.path.dirname(tel))
        ann = os.path.join(ann_dir, stem + '.beats')
        if not os.path.exists(ann):
            continue
        beats = [float(l.split()[0]) for l in open(ann) if l.split()]
        shifted = [a + 0.5 * (b - a) for a, b in zip(beats, beats[1:])]
        frames = resample(*read_tel(tel))
        on, off = bas(frames, beats), bas(frames, shifted)
        if on is None or off is None:
            continue
        bpm = 60.0 / statistics.median([b - a for a, b in zip(beats, beats[1:])])
        full = passes(on, off)
        half = half_time(frames, beats, shifted) if bpm >= HALF_TIME_BPM else None
        half_ok = half is not None and passes(*half)
        ok = full or half_ok
        rows.append({'file': stem, 'bpm': bpm, 'on': on, 'off': off, 'full': full,
                     'half_on': half and half[0], 'half_off': half and half[1],
                     'half': half_ok, 'pass': ok})
        if offsets:
            vals = [bas(frames, [b + o for b in beats]) for o in OFFSETS_S]
            for o, v in zip(OFFSETS_S, vals):
                scan[o].append(v)
            best.append(OFFSETS_S[max(range(len(vals)), key=lambda i: vals[i])])
        h = f"  half {half[0]:.3f} / {half[1]:.3f} {'pass' if half_ok else 'fail'}" if half else ''
        print(f"{stem:24s} {bpm:6.1f} BPM  on {on:.3f}  shifted {off:.3f}  full {'pass' if full else 'fail'}{h}  {'pass' if ok else 'FAIL'}")
    bands = [('60-90', 0, 90), ('90-120', 90, 120), ('120-150', 120, 150), ('150+', 150, 1e9)]
    synco = lambda r: r['file'].startswith(('hiphop', 'reggae'))
    def count(sel):
        s = [r for r in rows if sel(r)]
        return f"{sum(r['pass'] for r in s)}/{len(s)}"
    print()
    print(f"pass {count(lambda r: True)} (every beat: {sum(r['full'] for r in rows)}, half time adds {sum(r['pass'] and not r['full'] for r in rows)}); median on {statistics.median(r['on'] for r in rows):.3f} / shifted {statistics.median(r['off'] for r in rows):.3f}")
    print('  ' + '  '.join(f"{n}: {count(lambda r, a=a, b=b: a <= r['bpm'] < b)}" for n, a, b in bands) + f"  syncopated: {count(synco)}")
    if offsets and best:
        print('grid offset (ms, + = grid later)  mean BAS')
        for o in OFFSETS_S:
            print(f"  {o * 1000:+5.0f}  {statistics.mean(scan[o]):.3f}")
        print(f"median best offset {statistics.median(best) * 1000:+.0f} ms (negative: the servos' accents come before the beats)")
    json.dump(rows, open(os.path.join(runs_dir, 'show_bas.json'), 'w'), indent=1)

if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2], '--offsets' in sys.argv[3:])
