#!/usr/bin/env python3
"""Show-path beat alignment on annotated recordings (issue 19).

usage: show_bas.py ANN_DIR RUNS_DIR [--offsets]
For every RUNS_DIR/<stem>/telemetry.csv (from `replay` or `live` with --fast --bus sim),
BAS of the simulated servos' present positions (resampled to 30 fps from t = 0) on the
human beats ANN_DIR/<stem>.beats, and on the grid shifted by half of each inter-beat
interval. A file passes when BAS >= 0.30 and >= 0.10 above the shifted grid. A port of
mathdance's evaluation::metrics::bas (Bailando's BAS: mean channel speed, Gaussian
sigma 5 frames truncated at 4 sigma with reflected edges, strict local minima, kernel
sigma 3 frames). --offsets also scores every file on the human grid moved by -300..+300
ms and prints the mean BAS per offset and the median of each file's best: where the
servos' accents sit against the beats (a systematic offset is a latency the show path
mis-compensates). Pure Python."""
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
        ok = on >= 0.30 and on - off >= 0.10
        rows.append({'file': stem, 'bpm': bpm, 'on': on, 'off': off, 'pass': ok})
        if offsets:
            vals = [bas(frames, [b + o for b in beats]) for o in OFFSETS_S]
            for o, v in zip(OFFSETS_S, vals):
                scan[o].append(v)
            best.append(OFFSETS_S[max(range(len(vals)), key=lambda i: vals[i])])
        print(f"{stem:24s} {bpm:6.1f} BPM  on {on:.3f}  shifted {off:.3f}  {'pass' if ok else 'FAIL'}")
    bands = [('60-90', 0, 90), ('90-120', 90, 120), ('120-150', 120, 150), ('150+', 150, 1e9)]
    synco = lambda r: r['file'].startswith(('hiphop', 'reggae'))
    def count(sel):
        s = [r for r in rows if sel(r)]
        return f"{sum(r['pass'] for r in s)}/{len(s)}"
    print()
    print(f"pass {count(lambda r: True)}; median on {statistics.median(r['on'] for r in rows):.3f} / shifted {statistics.median(r['off'] for r in rows):.3f}")
    print('  ' + '  '.join(f"{n}: {count(lambda r, a=a, b=b: a <= r['bpm'] < b)}" for n, a, b in bands) + f"  syncopated: {count(synco)}")
    if offsets and best:
        print('grid offset (ms, + = grid later)  mean BAS')
        for o in OFFSETS_S:
            print(f"  {o * 1000:+5.0f}  {statistics.mean(scan[o]):.3f}")
        print(f"median best offset {statistics.median(best) * 1000:+.0f} ms (negative: the servos' accents come before the beats)")
    json.dump(rows, open(os.path.join(runs_dir, 'show_bas.json'), 'w'), indent=1)

if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2], '--offsets' in sys.argv[3:])
