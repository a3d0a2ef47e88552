#!/usr/bin/env python3
"""Reaction times of `mathdance live` on real recordings (issue 19, "Live").

make AUDIO_DIR ANN_DIR DIR [PARITY]: builds test recordings from annotated GTZAN excerpts
  (odd-numbered files, the hold-out half; PARITY 0: the even, development half):
  2 s silence | A[0:18 s] | B[0:14 s] (a different tempo, not an octave) | 4 s silence |
  A[18:28 s] | 2 s silence
and writes DIR/<name>.wav plus DIR/<name>.json (segments, true tempi, beat times).
score DIR RUNS: reads RUNS/<name>/state.csv (and telemetry.csv) written by
  mathdance live --fast --input file:DIR/<name>.wav --bus sim --out-dir RUNS/<name>
and prints per file and overall (median, worst), in beats of the music playing:
  start:   music starts -> the tracker's tempo within 4 % of the truth (or an octave)
           -> the rig dancing (state 'dancing'): 'dance after settle' in beats
  change:  A -> B, beats of B until the tracked tempo is B's (4 %, octaves allowed)
  stop:    music stops -> state no longer 'dancing'; and -> servo motion below a
           quarter of its dancing level and staying there for 1 s (telemetry), beats of B
  restart: as start, for A's return after the silence.
Pure Python (wave, json, statistics)."""
import json, os, statistics, sys, wave, array, glob, math

def read_beats(path):
    out = []
    for line in open(path):
        f = line.split()
        if f:
            out.append(float(f[0]))
    return out

def tempo_of(beats):
    ibi = [b - a for a, b in zip(beats, beats[1:])]
    return 60.0 / statistics.median(ibi)

def read_wav(path):
    with wave.open(path) as w:
        assert w.getsampwidth() == 2 and w.getnchannels() == 1, path
        rate = w.getframerate()
        data = array.array('h', w.readframes(w.getnframes()))
    return rate, data

def make(audio_dir, ann_dir, out_dir, parity=1, n_pairs=10):
    os.makedirs(out_dir, exist_ok=True)
    files = sorted(glob.glob(os.path.join(audio_dir, '*.wav')))
    held = [f for f in files if int(os.path.basename(f).split('.')[1]) % 2 == parity]
    info = {}
    for f in held:
        stem = os.path.basename(f)[:-4]
        b = read_beats(os.path.join(ann_dir, stem + '.beats'))
        if len(b) > 8 and b[-1] > 27.0:
            info[stem] = (f, b, tempo_of(b))
    by_genre = {}
    for stem in info:
        by_genre.setdefault(stem.split('.')[0], []).append(stem)
    made = []
    for genre in sorted(by_genre):
        stems = by_genre[genre]
        pair = None
        for a in stems:
            for b in stems:
                if a == b:
                    continue
                r = info[b][2] / info[a][2]
                far = all(abs(r / o - 1.0) > 0.10 for o in (1.0, 2.0, 0.5))
                if far:
                    pair = (a, b)
                    break
            if pair:
                break
        if not pair:
            continue
        a, b = pair
        rate, da = read_wav(info[a][0])
        rate_b, db = read_wav(info[b][0])
        assert rate == rate_b
        sil = lambda s: array.array('h', [0] * int(s * rate))
        cut = lambda d, s0, s1: d[int(s0 * rate):int(s1 * rate)]
        segs = [('silence', None, 0, 2), ('A', a, 0, 18), ('B', b, 0, 14), ('silence', None, 0, 4),
                ('A', a, 18, 28), ('silence', None, 0, 2)]
        pcm = array.array('h')
        t = 0.0
        seg_out = []
        for kind, stem, s0, s1 in segs:
            dur = s1 - s0
            if stem is None:
                pcm.extend(sil(dur))
                seg_out.append({'kind': kind, 'start_s': t, 'end_s': t + dur})
            else:
                d = da if stem == a else db
                pcm.extend(cut(d, s0, s1))
                beats = [x - s0 + t for x in info[stem][1] if s0 <= x < s1]
                seg_out.append({'kind': kind, 'stem': stem, 'start_s': t, 'end_s': t + dur,
                                'tempo_bpm': info[stem][2], 'beats_s': beats})
            t += dur
        name = f'{a}+{b}'
        with wave.open(os.path.join(out_dir, name + '.wav'), 'wb') as w:
            w.setnchannels(1); w.setsampwidth(2); w.setframerate(rate)
            w.writeframes(pcm.tobytes())
        json.dump({'segments': seg_out}, open(os.path.join(out_dir, name + '.json'), 'w'), indent=1)
        # All beats, for BAS of the show path.
        with open(os.path.join(out_dir, name + '.beats'), 'w') as fb:
            for s in seg_out:
                for x in s.get('beats_s', []):
                    fb.write(f'{x:.4f}\n')
        made.append(name)
        if len(made) >= n_pairs:
            break
    print('\n'.join(made))

def read_state(path):
    rows = []
    with open(path) as f:
        head = f.readline().strip().split(',')
        for line in f:
            v = dict(zip(head, line.strip().split(',')))
            rows.append((float(v['audio_s']), float(v['tempo_bpm']) if v['tempo_bpm'] else None,
                         v['state'], float(v['delay_s'])))
    return rows

def read_motion(path):
    """Per tick: t and the summed absolute change of present positions (deg); empty without
    a telemetry file (a tracker-only run of the `tempo_trace` example)."""
    out = []
    if not os.path.exists(path):
        return out
    with open(path) as f:
        head = f.readline().strip().split(',')
        pos = [i for i, h in enumerate(head) if h.startswith('pos:')]
        prev = None
        for line in f:
            v = line.strip().split(',')
            try:
                t = float(v[0]); p = [float(v[i]) for i in pos]
            except (ValueError, IndexError):
                continue
            if prev is not None:
                out.append((t, sum(abs(a - b) for a, b in zip(p, prev[1])) / max(t - prev[0], 1e-6)))
            prev = (t, p)
    return out

def near(t, truth, octaves=True):
    if t is None:
        return False
    for o in ((1.0, 2.0, 0.5) if octaves else (1.0,)):
        if abs(t / (truth * o) - 1.0) <= 0.04:
            return True
    return False

def settle_time(rows, t0, t1, truth, hold_s=2.0):
    """First time in [t0, t1) from which the tracked tempo stays near the truth for hold_s
    (or to t1)."""
    cand = None
    for t, tempo, _, _ in rows:
        if t < t0 or t >= t1:
            continue
        if near(tempo, truth):
            if cand is None:
                cand = t
            if t - cand >= hold_s:
                return cand
        else:
            cand = None
    return cand

def first_state(rows, t0, t1, pred):
    for t, _, s, _ in rows:
        if t0 <= t < t1 and pred(s):
            return t
    return None

def score(data_dir, runs_dir):
    res = {'start_settle': [], 'start_dance_after_settle': [], 'change': [], 'stop_state': [],
           'stop_motion': [], 'restart_settle': [], 'restart_dance_after_settle': [], 'delay_beats': []}
    missing = []
    for js in sorted(glob.glob(os.path.join(data_dir, '*.json'))):
        name = os.path.basename(js)[:-5]
        run = os.path.join(runs_dir, name)
        st = os.path.join(run, 'state.csv')
        if not os.path.exists(st):
            missing.append(name); continue
        segs = json.load(open(js))['segments']
        rows = read_state(st)
        motion = read_motion(os.path.join(run, 'telemetry.csv'))
        a1, b, quiet, a2 = segs[1], segs[2], segs[3], segs[4]
        line = [name]
        def beats(x, seg):
            return None if x is None else x * seg['tempo_bpm'] / 60.0
        for key, seg in (('start', a1), ('restart', a2)):
            s = settle_time(rows, seg['start_s'], seg['end_s'], seg['tempo_bpm'])
            d = first_state(rows, s if s is not None else seg['end_s'], seg['end_s'], lambda x: x == 'dancing')
            res[key + '_settle'].append(beats(None if s is None else s - seg['start_s'], seg))
            res[key + '_dance_after_settle'].append(beats(None if d is None or s is None else max(d - s, 0.0), seg))
            line.append(f"{key}: settle {fmt(res[key + '_settle'][-1])} b, dance +{fmt(res[key + '_dance_after_settle'][-1])} b")
        s = settle_time(rows, b['start_s'], b['end_s'], b['tempo_bpm'])
        res['change'].append(beats(None if s is None else s - b['start_s'], b))
        line.append(f"change: {fmt(res['change'][-1])} b")
        t = first_state(rows, quiet['start_s'], quiet['end_s'], lambda x: x != 'dancing')
        res['stop_state'].append(beats(None if t is None else t - quiet['start_s'], b))
        # Motion level: median speed while B plays (after its first 4 s), then the first
        # 0.1-s window after the stop under a quarter of it.
        dancing = [v for tt, v in motion if b['start_s'] + 4 <= tt < b['end_s']]
        stop_m = None
        if dancing:
            level = statistics.median(dancing)
            win = [(tt, v) for tt, v in motion if quiet['start_s'] <= tt < quiet['end_s']]
            # The first tick from which every 0.1-s mean stays under the threshold for 1 s.
            means = []
            for i in range(len(win)):
                seg_v = [v for tt, v in win[i:] if tt < win[i][0] + 0.1]
                means.append((win[i][0], statistics.mean(seg_v)))
            for i, (t0, _) in enumerate(means):
                ahead = [m for tt, m in means[i:] if tt < t0 + 1.0]
                if ahead and max(ahead) < 0.25 * level:
                    stop_m = t0 - quiet['start_s']; break
        res['stop_motion'].append(beats(stop_m, b))
        line.append(f"stop: state {fmt(res['stop_state'][-1])} b, motion {fmt(res['stop_motion'][-1])} b")
        dl = [d * a1['tempo_bpm'] / 60 for t, _, _, d in rows if a1['start_s'] + 8 <= t < a1['end_s']]
        res['delay_beats'].append(statistics.median(dl) if dl else None)
        line.append(f"delay {fmt(res['delay_beats'][-1])} b")
        print(' | '.join(line))
    print()
    summary = {}
    for k, v in res.items():
        ok = [x for x in v if x is not None]
        summary[k] = {'n': len(v), 'never': len(v) - len(ok),
                      'median_beats': statistics.median(ok) if ok else None,
                      'worst_beats': max(ok) if ok else None}
        print(f"{k:28s} n {len(v):2d}  never {len(v) - len(ok)}  median {fmt(summary[k]['median_beats'])}  worst {fmt(summary[k]['worst_beats'])} beats")
    if missing:
        print('missing runs:', ', '.join(missing))
    json.dump(summary, open(os.path.join(runs_dir, 'reaction_summary.json'), 'w'), indent=1)

def fmt(x):
    return '—' if x is None else f'{x:.2f}'

if __name__ == '__main__':
    if sys.argv[1] == 'make':
        make(sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5]) if len(sys.argv) > 5 else 1)
    else:
        score(sys.argv[2], sys.argv[3])
