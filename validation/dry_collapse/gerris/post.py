#!/usr/bin/env python3
"""Post-process one Gerris run of column_muI.gfs.
(from ../shared/peers/gerris (../shared/peers/gerris/post.py), adapted: the original outputs are
unchanged; the jackson2d additions are marked "jackson2d addition" below.)

usage: python3 post.py RUNDIR A LEVEL LDOMAIN OUTPREFIX [RESULTS_JSONL]

jackson2d additions: the one-grain front with linear interpolation of h(x) (x_f_one_grain_interp,
the definition jackson2d uses), a column x_f_one_grain_interp in OUTPREFIX_front.csv, t95, the
deposit slope, microseconds of CPU per cell-step, and (if RESULTS_JSONL is given) one flat JSON line
per run (a, level) written/replaced in RESULTS_JSONL.

Reads the leaf-cell dumps snap-<t>.txt (x y z T U V P Dx), the Gerris scalar
logs (xf, hwall, ekin, mass, log-time, timing, time-v.txt) and writes
  OUTPREFIX_front.csv    t, t*=t/sqrt(H_i/g), x_f, x_f_gerris, h_wall, h_wall_gerris, ekin
  OUTPREFIX_profile_tstop.csv / _profile_tend.csv : x, h(x)
and prints one JSON line of summary numbers.
Lengths are in units of L_i (=1), time in sqrt(L_i/g).
"""
import glob, json, os, re, sys
import numpy as np

run, A, LEVEL, LD, pre = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
RESULTS = sys.argv[6] if len(sys.argv) > 6 else None   # jackson2d addition
dmin = LD / 2**LEVEL
D_GRAIN = 0.04623   # grain diameter in units of L_i, as in column_muI.gfs
nb = int(round(LD / dmin))

def load(fn):
    a = np.loadtxt(fn, comments='#')
    return a

def integrals(a):
    """column integrals h(x) and row integrals w(y) of the VOF field T"""
    x, y, T, dx = a[:, 0], a[:, 1], a[:, 3], a[:, 7] * LD  # ftt_cell_size is in box units
    h = np.zeros(nb); w = np.zeros(nb)
    i0 = np.rint((x - dx / 2) / dmin).astype(int); n = np.rint(dx / dmin).astype(int)
    j0 = np.rint((y - dx / 2) / dmin).astype(int)
    m = T > 0
    for i, j, k, t, d in zip(i0[m], j0[m], n[m], T[m], dx[m]):
        h[i:i + k] += t * d
        w[j:j + k] += t * d
    return h, w

snaps = []
for fn in glob.glob(os.path.join(run, 'snap-*.txt')):
    t = float(re.search(r'snap-(.*)\.txt', fn).group(1))
    snaps.append((t, fn))
snaps.sort()

def norm_log(fn):
    out = {}
    if not os.path.exists(fn): return out
    for line in open(fn):
        mm = re.search(r'time:\s*(\S+).*infty:\s*(\S+)', line)
        if mm: out[round(float(mm.group(1)), 6)] = float(mm.group(2))
    return out
def sum_log(fn):
    out = {}
    if not os.path.exists(fn): return out
    for line in open(fn):
        mm = re.search(r'time:\s*(\S+)\s+sum:\s*(\S+)', line)
        if mm: out[round(float(mm.group(1)), 6)] = float(mm.group(2))
    return out
xfg, hwg, ek, mass = norm_log(os.path.join(run, 'xf')), norm_log(os.path.join(run, 'hwall')), sum_log(os.path.join(run, 'ekin')), sum_log(os.path.join(run, 'mass'))

rows = []; profiles = {}
for t, fn in snaps:
    h, w = integrals(load(fn))
    xf = w.max()            # extent of the material along the best-filled row (sub-cell, VOF)
    hw = h[0]               # height in the first column of cells at the wall
    profiles[t] = h
    key = round(t, 6)
    rows.append((t, t / np.sqrt(A), xf, xfg.get(key, np.nan), hw, hwg.get(key, np.nan), ek.get(key, np.nan)))
rows = np.array(rows)
np.savetxt(pre + '_front.csv', rows, delimiter=',', fmt='%.6g',
           header='t_sqrt_Li_over_g,t_star_sqrt_Hi_over_g,x_f_over_Li,x_f_gerris_interface,h_wall_over_Li,h_wall_gerris_interface,E_kin_grains', comments='')

# arrest: first time the grain kinetic energy falls below 1% of its maximum
et = np.array(sorted(ek.items()))
imax = et[:, 1].argmax(); emax = et[imax, 1]
after = np.where((et[:, 0] > et[imax, 0]) & (et[:, 1] < 0.01 * emax))[0]
t_stop = et[after[0], 0] if len(after) else np.nan
# snapshot closest to (>=) t_stop
ts = [t for t, _ in snaps]
t_snap = min([t for t in ts if t >= t_stop - 1e-9], default=ts[-1]) if np.isfinite(t_stop) else ts[-1]
xc = (np.arange(nb) + 0.5) * dmin
res = {'a': A, 'level': LEVEL, 'dx': dmin, 'cells_per_Hi': A / dmin, 'E_kin_max': emax, 't_Ekin_max': et[imax, 0],
       't_stop_1pct': t_stop, 't_stop_star': t_stop / np.sqrt(A)}
for tag, tt in (('tstop', t_snap), ('tend', ts[-1])):
    h = profiles[tt]
    last = np.nonzero(h > 0)[0]
    np.savetxt(pre + '_profile_%s.csv' % tag, np.c_[xc[:last[-1] + 2], h[:last[-1] + 2]], delimiter=',', fmt='%.6g',
               header='x_over_Li,h_over_Li  (t=%g, column integral of the VOF tracer)' % tt, comments='')
    r = rows[[i for i, t in enumerate(ts) if t == tt][0]]
    # front where the deposit is at least one grain thick (h >= d): robust to the sub-grain tongue
    thick = np.nonzero(h >= D_GRAIN)[0]
    L_f_d = float(xc[thick[-1]] + dmin / 2) if len(thick) else np.nan
    res[tag] = {'t': tt, 'L_f': r[2], 'runout_r': r[2] - 1.0, 'L_f_gerris_interface': r[3],
                'L_f_one_grain': L_f_d, 'runout_r_one_grain': L_f_d - 1.0, 'H_f': h.max(), 'h_wall': h[0],
                'x_of_hmax': xc[h.argmax()], 'area': float(h.sum() * dmin)}
# time at which the front has covered 99% of its run-out at arrest
r_stop = res['tstop']['runout_r']
i99 = np.nonzero(rows[:, 2] - 1.0 >= 0.99 * r_stop)[0]
res['t_front99'] = float(rows[i99[0], 0]) if len(i99) else np.nan
res['t_front99_star'] = res['t_front99'] / np.sqrt(A)
res['mass_t0'] = mass.get(0.0, np.nan); res['mass_end'] = list(mass.values())[-1] if mass else np.nan
# cost
lt = [l for l in open(os.path.join(run, 'log-time')) if l.startswith('step')]
res['last_logged_step'] = int(lt[-1].split()[1])
tim = open(os.path.join(run, 'timing')).read()
mm = re.search(r'Timing summary:\s*(\d+) timesteps\s*(\S+) node.timestep/s', tim); res['steps'] = int(mm.group(1)); res['node_timestep_per_s'] = float(mm.group(2))
mm = re.search(r'domain size:\s*\n\s*min:\s*(\d+) avg:\s*(\d+)\s*\|\s*\d+ max:\s*(\d+)', tim)
res['cells_min_avg_max'] = [int(mm.group(1)), int(mm.group(2)), int(mm.group(3))]
tv = open(os.path.join(run, 'time-v.txt')).read()
w = re.search(r'Elapsed \(wall clock\) time.*: (\S+)', tv).group(1).split(':')
res['wall_s'] = sum(float(v) * 60**k for k, v in enumerate(reversed(w)))
res['user_s'] = float(re.search(r'User time \(seconds\): (\S+)', tv).group(1))
res['sys_s'] = float(re.search(r'System time \(seconds\): (\S+)', tv).group(1))
res['maxrss_MB'] = int(re.search(r'Maximum resident set size \(kbytes\): (\d+)', tv).group(1)) / 1024
res['cpu_percent'] = re.search(r'Percent of CPU this job got: (\S+)', tv).group(1)
# ---------------------------------------------------------------- jackson2d addition
def front_one_grain_interp(h):
    """farthest point where h >= d, the crossing located by linear interpolation of h between the
    centre of the last cell with h >= d and the centre of the next cell (jackson2d definition)"""
    thick = np.nonzero(h >= D_GRAIN)[0]
    if not len(thick): return np.nan
    i = thick[-1]
    if i + 1 >= nb: return float(xc[i])
    return float(xc[i] + (h[i] - D_GRAIN) / (h[i] - h[i + 1]) * dmin)

def end_of_top(h, hf):
    """L_b: largest x where h >= 0.98 H_f, interpolated in the same way as the front"""
    lev = 0.98 * hf
    top = np.nonzero(h >= lev)[0]
    i = top[-1]
    if i + 1 >= nb: return float(xc[i])
    return float(xc[i] + (h[i] - lev) / (h[i] - h[i + 1]) * dmin)

xf1 = np.array([front_one_grain_interp(profiles[t]) for t in ts])
np.savetxt(pre + '_front.csv', np.c_[rows, xf1], delimiter=',', fmt='%.6g',
           header='t_sqrt_Li_over_g,t_star_sqrt_Hi_over_g,x_f_over_Li,x_f_gerris_interface,h_wall_over_Li,h_wall_gerris_interface,E_kin_grains,x_f_one_grain_interp', comments='')
for tag, tt in (('tstop', t_snap), ('tend', ts[-1])):
    h = profiles[tt]
    L_f1 = front_one_grain_interp(h)
    L_b = end_of_top(h, h.max())
    res[tag].update({'L_f_one_grain_interp': L_f1, 'runout_r_one_grain_interp': L_f1 - 1.0,
                     'L_b_098Hf': L_b, 'deposit_slope': float(h.max() / (L_f1 - L_b)),
                     'x_max_material': float(xc[np.nonzero(h > 0)[0][-1]] + dmin / 2)})
def t_reach(frac, r_ref):
    """first snapshot-interval crossing of x_f1(t) - 1 = frac*r_ref, linear in time"""
    target = frac * r_ref
    k = np.nonzero(xf1 - 1.0 >= target)[0]
    if not len(k): return np.nan
    k = k[0]
    if k == 0: return float(ts[0])
    t0, t1, f0, f1 = ts[k - 1], ts[k], xf1[k - 1] - 1.0, xf1[k] - 1.0
    return float(t0 + (target - f0) / (f1 - f0) * (t1 - t0))
res['t95'] = t_reach(0.95, res['tstop']['runout_r_one_grain_interp'])
res['t95_star'] = res['t95'] / np.sqrt(A)
res['t95_end'] = t_reach(0.95, res['tend']['runout_r_one_grain_interp'])
res['snapshot_dt'] = float(np.median(np.diff(ts)))
res['us_per_cell_step'] = res['user_s'] * 1e6 / (res['steps'] * res['cells_min_avg_max'][1])
res['mass_loss_rel'] = 1.0 - res['mass_end'] / res['mass_t0']
# re-mobilisation check: does E_kin rise above 1 % of its peak again after t_stop?
late = et[et[:, 0] > t_stop, 1] if np.isfinite(t_stop) else np.array([])
res['E_kin_max_after_tstop_over_max'] = float(late.max() / emax) if len(late) else np.nan
res['remobilised_after_tstop'] = bool(len(late) and late.max() >= 0.01 * emax)
res['ldomain'] = LD
if RESULTS:
    st, en = res['tstop'], res['tend']
    flat = {'a': A, 'level': LEVEL, 'ldomain': LD, 'dx': dmin, 'cells_per_Hi': A / dmin,
            't_stop': t_stop, 't_stop_snapshot': st['t'], 'E_kin_max': emax, 't_Ekin_max': float(et[imax, 0]),
            'runout_r': st['runout_r'], 'runout_r_one_grain': st['runout_r_one_grain'],
            'runout_r_one_grain_interp': st['runout_r_one_grain_interp'],
            'H_f': st['H_f'], 'h_wall': st['h_wall'], 't95': res['t95'], 'deposit_slope': st['deposit_slope'],
            'L_b': st['L_b_098Hf'], 'x_max_material': st['x_max_material'],
            't_end': en['t'], 'runout_r_end': en['runout_r'], 'runout_r_one_grain_end': en['runout_r_one_grain'],
            'runout_r_one_grain_interp_end': en['runout_r_one_grain_interp'], 'H_f_end': en['H_f'],
            'h_wall_end': en['h_wall'], 'deposit_slope_end': en['deposit_slope'], 'L_b_end': en['L_b_098Hf'],
            'x_max_material_end': en['x_max_material'], 't95_end': res['t95_end'],
            'E_kin_end_over_max': float(et[-1, 1] / emax),
            'E_kin_max_after_tstop_over_max': res['E_kin_max_after_tstop_over_max'],
            'remobilised_after_tstop': res['remobilised_after_tstop'],
            'mass_loss_rel': res['mass_loss_rel'], 'steps': res['steps'], 'avg_cells': res['cells_min_avg_max'][1],
            'max_cells': res['cells_min_avg_max'][2], 'user_s': res['user_s'], 'sys_s': res['sys_s'],
            'wall_s': res['wall_s'], 'maxrss_MB': res['maxrss_MB'], 'us_per_cell_step': res['us_per_cell_step'],
            'snapshot_dt': res['snapshot_dt']}
    flat = {k: (round(v, 6) if isinstance(v, float) else v) for k, v in flat.items()}
    lines = [l for l in open(RESULTS)] if os.path.exists(RESULTS) else []
    lines = [l for l in lines if l.strip() and not (json.loads(l)['a'] == A and json.loads(l)['level'] == LEVEL
                                                    and json.loads(l).get('ldomain', LD) == LD)]
    lines.append(json.dumps(flat) + '\n')
    lines.sort(key=lambda l: (json.loads(l)['a'], json.loads(l)['level']))
    open(RESULTS, 'w').writelines(lines)
# ---------------------------------------------------------------- end of jackson2d addition
print(json.dumps(res))
