"""Start transients: stick-slip trains whose period shrinks as the knee speeds up.

A motion that starts from rest passes through the stick-slip range while its speed ramps
up: 4-15 slips in its first ~0.1 s, the period shrinking from ~20 ms to ~5 ms (a chirp).
The local period of `periodic.local_periods` assumes a slowly varying period, so such a
chirp with a missed slip is cut into its regular pieces, and a chirp of weak slips (5-10
noise sds, below the event threshold) seeds no burst at all.

Here the chirp is tracked by its own model: the slip rate rising linearly over the last
few slips (a phase quadratic in time, the speed ramping up), so the next slip is predicted
from the trend of the gaps, not from their median, and a missed slip is one predicted slot
without a candidate (its slips are inferred there, as the period rules do; the slot after
it, predicted two steps ahead, is sqrt(2) wider). Tracking starts
from three candidates scoring above `CHIRP_GATE` whose second gap is shorter than the
first, runs forward while the predicted slots hold candidates and stops where the period
no longer shrinks (the plateau is the period rules'); it ends at a found slip that follows
a found one (a candidate one slot beyond a missed slip is as likely background). A chirp
is kept when

- it has `MIN_FOUND` found slips, its last gap at most `MAX_END_RATIO` of its first, and
  their scores within `MAX_SCORE_SPREAD` of each other (a slip's amplitude does not depend
  on the velocity; an impact's echoes fade);
- random candidates would rarely fill its slots (`MIN_SURPRISE`): their rate is that of
  candidates as strong as its weakest slip over the second before it (the knee at rest);
  and, slot by slot, would rarely put a candidate as strong as its slip there (the same
  `MIN_SURPRISE`, `_joint_surprise`): a chirp of slips barely above the gate among
  background candidates as strong is what random candidates make;
- between its slips there are no more such candidates than that rate gives
  (`MAX_CROWDING`): the knee sticks silently between two slips, so a chirp taken from
  every second or third slip of a denser train is none;
- and no burst lies in the `MIN_QUIET_S` before it (`chirp_slips_outside`). A lone event
  there does not count: a click or a lone break-away is no stick-slip (5000 of the
  drift-patchy case at 34.65 s: a 12-slip transient scoring 11-17 noise sds, two lone
  events 0.12 and 0.23 s before it: with events in the rule, 4 of its slips counted).

It then adds the slips that no burst has: before, between and after the bursts it meets.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np
from scipy.stats import poisson

from vag.pipeline.detectors.bursts import slip_times

#: Candidates scoring above this many noise sds may be slips of a chirp.
CHIRP_GATE = 5.0
#: The first gap of a chirp is at most this long, s (the slowest start transient's ~20 ms).
MAX_FIRST_GAP_S = 0.022
#: Successive gaps of a chirp shrink by at most this factor (20 -> 13 ms: 0.65) ...
MIN_GAP_RATIO = 0.55
#: ... and at least by this one (a train whose period no longer shrinks is a plateau,
#: which the period rules follow).
MAX_GAP_RATIO = 0.98
#: A chirp's found slips, at least.
MIN_FOUND = 4
#: Its period shrinks to at most this share of its first gap.
MAX_END_RATIO = 0.8
#: Its found slips score within this factor of each other: a slip's amplitude does not
#: depend on the velocity and the gain drifts slowly.
MAX_SCORE_SPREAD = 2.5
#: Missed slips in a row that end the tracking.
MAX_MISSED = 1
#: A chirp ends where a gap is more than this share of the gap this many before it.
PLATEAU_RATIO = 0.97
PLATEAU_LAG = 3
#: Slips used to fit the local rate trend.
FIT_SLIPS = 5
#: The background rate of gated candidates is taken over this window before a chirp,
#: up to this guard before its first slip, s.
QUIET_WINDOW_S = 1.0
QUIET_GUARD_S = 0.004
#: At least this much of it, s; and no burst may lie in it but for the last
#: `MISSED_LEAD_S` (two slow first gaps).
MIN_QUIET_S = 0.25
MISSED_LEAD_S = 0.05
#: A chirp is kept when random candidates at that rate would fill its slots with at most
#: this chance, -log10 (and fill them as strongly, slot by slot: `_joint_surprise`).
MIN_SURPRISE = 4.0
#: ... and would put as many candidates between its slips with at least this chance.
MAX_CROWDING = 0.01


def _predict(t: Sequence[float], n: Sequence[float]) -> float:
    """Time of slip n[-1] + 1 from a phase quadratic in time fitted to the last slips
    (lists or arrays; in Python floats, a few steps per chirp: no arrays to make)."""
    t, n = t[-FIT_SLIPS:], n[-FIT_SLIPS:]
    t0, n0 = float(t[-1]), float(n[-1])
    a, b, c = _phase_fit([float(v) - t0 for v in t], [float(v) - n0 for v in n])
    if len(t) < 3:
        return t0 + 1.0 / b if b > 0 else np.nan
    # a x^2 + b x + c0 = 1 (the next slip), the root after t0
    c0 = c - 1.0
    if b <= 0:
        return np.nan
    if abs(a) < 1e-12:
        return t0 - c0 / b
    disc = b * b - 4 * a * c0
    if disc < 0:
        return np.nan
    root = (-b + math.sqrt(disc)) / (2 * a)
    return t0 + root if root > 0 else np.nan


def _phase_fit(x: list[float], y: list[float]) -> tuple[float, float, float]:
    """Least-squares ``y = a x^2 + b x + c`` over the points (a line, a = 0, for two),
    as `numpy.polyfit` (to ~1e-14 s in the predicted time) at a tenth of its cost: the
    fit is made in ``u = (x - mean) / max |x - mean|``, where the normal equations are well
    conditioned, solved by Cramer's rule, and mapped back. Coincident times (no unique
    fit: a determinant ~0 in u) go to `numpy.polyfit` itself."""
    k = len(x)
    xm = sum(x) / k
    s = max(abs(v - xm) for v in x)
    if s > 0 and k == 2:  # the line through both
        b = (y[1] - y[0]) / (x[1] - x[0])
        return 0.0, b, y[0] - b * x[0]
    if s > 0 and k > 2:
        u = [(v - xm) / s for v in x]
        s1, s2 = sum(u), sum(v * v for v in u)
        s3, s4 = sum(v**3 for v in u), sum(v**4 for v in u)
        t0, t1 = sum(y), sum(v * w for v, w in zip(u, y, strict=True))
        t2 = sum(v * v * w for v, w in zip(u, y, strict=True))
        # [[s4 s3 s2] [s3 s2 s1] [s2 s1 k]] (alpha beta gamma) = (t2 t1 t0)
        c11, c12, c13 = s2 * k - s1 * s1, s3 * k - s1 * s2, s3 * s1 - s2 * s2
        det = s4 * c11 - s3 * c12 + s2 * c13
        if det > 1e-9 * k**3:  # of order k^3 for times spread over [-1, 1]
            alpha = (t2 * c11 - s3 * (t1 * k - s1 * t0) + s2 * (t1 * s1 - s2 * t0)) / det
            beta = (s4 * (t1 * k - s1 * t0) - t2 * c12 + s2 * (s3 * t0 - t1 * s2)) / det
            gamma = (s4 * (s2 * t0 - s1 * t1) - s3 * (s3 * t0 - s2 * t1) + t2 * c13) / det
            a = alpha / (s * s)
            return a, beta / s - 2 * a * xm, a * xm * xm - beta * xm / s + gamma
    c = [float(v) for v in np.polyfit(x, y, min(2, k - 1))]
    return (0.0, c[0], c[1]) if k < 3 else (c[0], c[1], c[2])


def _track(first: int, second: int, third: int, pt: np.ndarray, min_period_s: float,
           slot_s: float, slot_fraction: float
           ) -> tuple[list[int], list[float], list[float], list[bool]]:
    """Found candidates (indices into `pt`), inferred slip times and, per slot after the
    first slip, its width (s) and whether it was found, of a chirp started by three
    candidates; a slot is +- min(`slot_s`, `slot_fraction` x period) around the
    predicted slip, as the period rules' slots."""
    found = [first, second, third]
    kept = 2
    t = [pt[first], pt[second], pt[third]]
    n = [0, 1, 2]
    inferred: list[float] = []
    pending: list[float] = []
    # the slots' widths after the first slip (the seed's two from its gaps), s
    widths = [2 * min(slot_s, slot_fraction * (pt[second] - pt[first])),
              2 * min(slot_s, slot_fraction * (pt[third] - pt[second]))]
    kinds = [True, True]  # per slot in `widths`: found (True) or inferred
    misses = 0
    while True:
        nxt = _predict(t, n)
        if not np.isfinite(nxt):
            break
        period = nxt - t[-1]
        if period < min_period_s or period > MAX_FIRST_GAP_S:
            break
        # a slot predicted across a missed slip is predicted two steps ahead: its error
        # adds up over both, so it is sqrt(2) wider (the slot's width enters the surprise)
        tol = min(slot_s, slot_fraction * period) * np.sqrt(1 + misses)
        widths.append(2 * tol)
        kinds.append(False)
        lo, hi = np.searchsorted(pt, [nxt - tol, nxt + tol])
        if hi > lo:
            j = int(lo + np.argmin(np.abs(pt[lo:hi] - nxt)))
            found.append(j)
            kinds[-1] = True
            inferred += pending
            pending = []
            kept = len(widths)
            t.append(float(pt[j]))
            n.append(n[-1] + 1)
            misses = 0
            if len(t) > PLATEAU_LAG + 1 and (t[-1] - t[-2]) > PLATEAU_RATIO * (
                    t[-1 - PLATEAU_LAG] - t[-2 - PLATEAU_LAG]):
                break  # the period no longer shrinks: the plateau is the period rules'
        else:
            misses += 1
            if misses > MAX_MISSED:
                break
            pending.append(nxt)
            t.append(nxt)
            n.append(n[-1] + 1)
    # the trailing inferred slots (`pending`) are not kept: a train ends where slips do,
    # and not in a found slip beyond a missed one (the candidate one slot further on is as
    # likely background as the next slip: the period rules' `_trim`)
    kinds = kinds[:kept]
    while len(found) > 3 and not kinds[-2]:
        found.pop()
        kinds.pop()
        while not kinds[-1]:
            kinds.pop()
            inferred.pop()
    return found, inferred, widths[:len(kinds)], kinds


def _surprise(found: int, width_s: float, rate_hz: float) -> float:
    """-log10 of the chance that random candidates at `rate_hz` fill `found` - 1 of the
    chirp's slots after its first slip (Poisson, slots of `width_s` in all)."""
    return float(-poisson.logsf(found - 2, rate_hz * width_s) / np.log(10))


def _joint_surprise(slip_scores: np.ndarray, widths_s: list[float], kinds: list[bool],
                    background: np.ndarray, quiet_s: float) -> float:
    """-log10 of the chance that random candidates fill the chirp's slots as strongly as
    its slips do: per found slot after the first slip (`slip_scores[1:]`, in order of the
    `kinds` that are True) the chance p that the background (`background`: its scores,
    sorted, over `quiet_s` s) puts a candidate as strong as that slip in a slot of its
    width, combined over all its slots, found or not, by Fisher's method (an empty slot
    is a test that gave no evidence, p = 1). A chirp of slips barely above the gate,
    where the background's candidates are that strong too, is what random candidates
    make; `_surprise` counts only the weakest slip's strength, for all slots alike."""
    n = background.size - np.searchsorted(background, slip_scores[1:])
    rate = (n + 1) / quiet_s  # (as `_surprise`'s rate: never zero)
    found_w = np.array([w for w, k in zip(widths_s, kinds, strict=True) if k])
    half_x = -float(np.sum(np.log(-np.expm1(-rate * found_w))))  # chi^2 / 2
    # chi^2 with 2 dof per slot: its survival is the Poisson chance of < len(kinds) at
    # half_x, exp(-half_x) sum_i<k half_x^i / i! (as `poisson.logcdf`, at a tenth of its cost)
    term = total = 1.0
    for i in range(1, len(kinds)):
        term *= half_x / i
        total += term
    return (half_x - math.log(total)) / math.log(10)


def _crowded(found: list[int], weakest: float, pt: np.ndarray, ps: np.ndarray,
             rate_hz: float) -> bool:
    """Whether more candidates than the background gives (`rate_hz`, at most
    `MAX_CROWDING` chance) lie between a chirp's first and last found slip (indices
    `found` into the candidates at `pt` s, scoring `ps`), as strong as its weakest.

    A knee sticks silently between two slips, so inside a start transient there is only
    background; candidates there as strong as its slips are another train's, whose slips
    the chirp took every second or third of (a constant-speed train at 2, 2.5 and 3 times
    its period looks like a shrinking one)."""
    a, b = found[0], found[-1]
    others = int(np.count_nonzero(ps[a + 1:b] >= weakest)) - (len(found) - 2)
    return others > 0 and bool(poisson.sf(others - 1, rate_hz * (pt[b] - pt[a])) < MAX_CROWDING)


def chirp_trains(times: np.ndarray, scores: np.ndarray, *, gate: float, min_period_s: float,
                 slot_s: float, slot_fraction: float, busy_s: np.ndarray | None = None
                 ) -> list[list[tuple[float, int]]]:
    """Start transients among the candidates (`times` s, `scores` noise sds): per chirp its
    slips as (time, candidate index; -1 where inferred), in time order; the chirps most
    unlike random candidates first. `min_period_s`: the shortest gap; a slot is +-
    min(`slot_s`, `slot_fraction` x period) around the predicted slip. Candidates score
    above `CHIRP_GATE` and the period rules' `gate` (``gate_sigma`` 1e9: none).

    `busy_s` (sorted; `busy_times`): no chirp is tracked from a first slip that has one of
    these times in the `MIN_QUIET_S` before it (but for the last `MISSED_LEAD_S`), as
    `chirp_slips_outside` would drop it: inside a long train no seed is tried at all."""
    pool = np.flatnonzero(scores > max(CHIRP_GATE, gate))
    pt, ps = times[pool], scores[pool]
    if busy_s is not None and pt.size:
        a, b = np.searchsorted(busy_s, [pt - MIN_QUIET_S, pt - MISSED_LEAD_S])
        seeds = np.flatnonzero(b <= a)
    else:
        seeds = np.arange(pt.size)
    found_all: list[tuple[float, list[int], list[float]]] = []
    t0 = float(times[0]) if times.size else 0.0  # (no seeds without candidates)
    for i, quiet_s, (a, b), starts in _seed_starts(pt, seeds, t0, min_period_s):
        before = None  # the scores of the background, sorted (once a chirp is scored)
        best = None
        for j, k_lo, k_hi in starts:
            for k in range(k_lo, k_hi):
                seed = (ps[i], ps[j], ps[k])  # a chirp keeps them: their spread is its least
                if max(seed) > MAX_SCORE_SPREAD * min(seed):
                    continue  # (as below, without tracking it: the scores are > 0)
                found, inferred, widths, kinds = _track(i, j, k, pt, min_period_s, slot_s,
                                                        slot_fraction)
                if len(found) < MIN_FOUND:
                    continue
                ft = pt[found]
                if ft[-1] - ft[-2] > MAX_END_RATIO * (ft[1] - ft[0]):
                    continue  # the period must shrink
                level = ps[found]
                weakest = float(np.min(level))
                if np.max(level) > MAX_SCORE_SPREAD * weakest:
                    continue  # slips of one size (an impact's echoes fade)
                # random candidates as strong as the chirp's weakest found slip
                if before is None:
                    before = np.sort(scores[pool[a:b]])
                n_bg = before.size - np.searchsorted(before, weakest)
                rate = (n_bg + 1) / quiet_s
                if _crowded(found, weakest, pt, ps, rate):
                    continue  # every few slips of a denser train (an alias), no chirp
                sur = _surprise(len(found), float(np.sum(widths)), rate)
                if best is None or sur > best[0]:
                    best = (sur, found, inferred, level, widths, kinds)
        if best is not None and best[0] >= MIN_SURPRISE and _joint_surprise(
                *best[3:], before, quiet_s) >= MIN_SURPRISE:
            found_all.append(best[:3])
    # the most surprising first (`chirp_slips_outside` adds each one's slips not yet had)
    out: list[list[tuple[float, int]]] = []
    for _, found, inferred in sorted(found_all, key=lambda b: -b[0]):
        members = sorted([(float(pt[f]), int(pool[f])) for f in found]
                         + [(float(x), -1) for x in inferred])
        out.append(members)
    return out


def _seed_starts(pt: np.ndarray, seeds: np.ndarray, t0: float, min_period_s: float,
                 ) -> Iterator[tuple[int, float, tuple[int, int], list[tuple[int, int, int]]]]:
    """Per seed `i` (in order) that has the `MIN_QUIET_S` of background it needs: ``(i,
    quiet_s, (a, b), starts)``, with the seconds of its background window, that window
    as the range ``a:b`` of `pt` and ``starts``, the list of ``(j, k_lo, k_hi)``: a second
    slip j of a chirp (within `MAX_FIRST_GAP_S`, at least `min_period_s` on) and the range
    of third slips whose gap is `MIN_GAP_RATIO`-`MAX_GAP_RATIO` of the first. The
    arithmetic of the per-seed loop it replaces, for all seeds at once (a few
    candidates per seed: its overhead was half of `chirp_trains`)."""
    st = pt[seeds]
    lo = np.maximum(st - QUIET_WINDOW_S, t0)
    quiet = st - QUIET_GUARD_S - lo
    keep = np.flatnonzero(quiet >= MIN_QUIET_S)  # else too near the stream's start
    seeds, st, lo, quiet = seeds[keep], st[keep], lo[keep], quiet[keep]
    a, b = np.searchsorted(pt, lo), np.searchsorted(pt, st - QUIET_GUARD_S)
    first = seeds + 1
    count = np.searchsorted(pt, st + MAX_FIRST_GAP_S, side="right") - first
    owner = np.repeat(np.arange(seeds.size), count)
    j = first[owner] + np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
    g1 = pt[j] - st[owner]
    k_lo = np.searchsorted(pt, pt[j] + MIN_GAP_RATIO * g1)
    k_hi = np.searchsorted(pt, pt[j] + MAX_GAP_RATIO * g1)
    use = (g1 >= min_period_s) & (k_hi > k_lo)
    starts: dict[int, list[tuple[int, int, int]]] = {}
    for n, jj, kl, kh in zip(owner[use].tolist(), j[use].tolist(), k_lo[use].tolist(),
                             k_hi[use].tolist(), strict=True):
        starts.setdefault(n, []).append((jj, kl, kh))
    for n, triples in starts.items():  # (in seed order: `owner` is sorted)
        yield int(seeds[n]), quiet[n], (int(a[n]), int(b[n])), triples


def busy_times(bursts: list[list[tuple[float, int]]]) -> np.ndarray:
    """The slips of `bursts`, sorted, s: where a start transient cannot be (it starts from
    rest)."""
    return np.sort(np.concatenate([np.zeros(0), *map(slip_times, bursts)]))


def chirp_slips_outside(chirps: list[list[tuple[float, int]]],
                        bursts: list[list[tuple[float, int]]], busy_s: np.ndarray,
                        ) -> list[list[tuple[float, int]]]:
    """Per chirp (in order) that adds slips, those slips with the slips of the bursts and
    earlier chirps it meets. A slip is added when no burst or earlier chirp has it: not its
    candidate and no slip within half the chirp's gap there. So a chirp adds the slips
    before, between and after the bursts it meets and fills their gaps; inside them their
    own rules count. `busy_s`: `busy_times` of the bursts."""
    taken = {c for m in bursts for _, c in m if c >= 0}  # (the slips' own ints, no copies)
    had = [t for m in bursts for t, _ in m]  # (the slips' own floats: no copies of them)
    out: list[list[tuple[float, int]]] = []
    for chirp in chirps:
        t = np.array([m[0] for m in chirp])
        gaps = np.diff(t)
        # a start transient starts from rest: no burst (`busy_s`, `busy_times`)
        # just before it (but for the `MISSED_LEAD_S` before it: slips the chirp missed)
        a, b = np.searchsorted(busy_s, [t[0] - MIN_QUIET_S, t[0] - MISSED_LEAD_S])
        if b > a:
            continue
        half = 0.5 * np.minimum(np.concatenate((gaps[:1], gaps)),
                                np.concatenate((gaps, gaps[-1:])))
        near = np.sort(had)
        d = np.full(t.size, np.inf)
        if near.size:
            j = np.clip(np.searchsorted(near, t), 1, max(near.size - 1, 1))
            d = np.minimum(np.abs(t - near[j - 1]), np.abs(t - near[np.minimum(j, near.size - 1)]))
        keep = [m for m, x in zip(chirp, d < half, strict=True) if not x and m[1] not in taken]
        if keep:
            taken.update(c for _, c in keep if c >= 0)
            had += [x for x, _ in keep]
            # with the bursts (and earlier chirps) it meets, as one train (`_merge` unites
            # what overlaps, each slip once)
            lo, hi = t[0] - gaps[0], t[-1] + gaps[-1]
            out.append(sorted(keep + [m for b in (*bursts, *out) if b[0][0] <= hi and b[-1][0] >= lo
                                      for m in b]))
    return out
