#!/usr/bin/env python3
"""jackson2d addition: markdown tables (results, Richardson convergence, cost) from results.jsonl.
usage: python3 make_tables.py [results.jsonl]   (prints markdown to stdout)"""
import json, math, sys
fn = sys.argv[1] if len(sys.argv) > 1 else 'results.jsonl'
R = [json.loads(l) for l in open(fn) if l.strip()]
R = [r for r in R if not (r['a'] == 2.0 and r['ldomain'] == 4.0)]   # a = 2 in the box of 4 hits the wall
R.sort(key=lambda r: (r['a'], r['cells_per_Hi']))
f = lambda v, n=3: ('%.*f' % (n, v)) if isinstance(v, (int, float)) and math.isfinite(v) else 'n/a'

print('### Results at t_stop (E_kin < 1 % of its peak) and at the end time\n')
print('| a | LDOMAIN | level | cells/H_i | t_stop | r (outermost) | r one-grain interp | H_f | h_wall | t95 | slope H_f/(L_f-L_b) | L_b | t_end | r outermost, end | r one-grain interp, end | H_f end | slope end | E_kin(end)/max | mass loss |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for r in R:
    st = ' (*)' if r.get('remobilised_after_tstop') else ''
    print('| %g | %g | %d | %d | %s | %s | %s | %s | %s | %s | %s | %s | %g%s | %s | %s | %s | %s | %.4f | %.2f %% |' % (
        r['a'], r['ldomain'], r['level'], r['cells_per_Hi'], f(r['t_stop'], 2), f(r['runout_r']), f(r['runout_r_one_grain_interp']),
        f(r['H_f']), f(r['h_wall']), f(r['t95'], 2), f(r['deposit_slope']), f(r['L_b']), r['t_end'], st, f(r['runout_r_end']),
        f(r['runout_r_one_grain_interp_end']), f(r['H_f_end']), f(r['deposit_slope_end']), r['E_kin_end_over_max'],
        100 * r['mass_loss_rel']))

def rich(v1, v2, v3):
    """three levels, refinement ratio 2, coarse to fine: observed order and extrapolated value"""
    d12, d23 = v1 - v2, v2 - v3
    if d23 == 0 or d12 / d23 <= 0: return float('nan'), float('nan')
    p = math.log(d12 / d23, 2)
    return p, v3 - d23 / (2**p - 1)

print('\n(*) E_kin rose again above 1 % of its peak after t_stop (numerical kick, see README): end-time values not usable.')
print('\n### Convergence: Richardson extrapolation (refinement ratio 2) from the three finest levels, then from the three coarsest for comparison\n')
print('| a | quantity | cells/H_i used | values (coarse to fine) | observed order p | extrapolated | fine - extrapolated |')
print('|---|---|---|---|---|---|---|')
for a in sorted({r['a'] for r in R}):
    ra = [r for r in R if r['a'] == a]
    trip = [ra[-3:]] + ([ra[:3]] if len(ra) > 3 else [])
    for rr in trip:
        for q, lab in (('runout_r_one_grain_interp', 'r one-grain interp (t_stop)'), ('runout_r_one_grain_interp_end', 'r one-grain interp (end)'),
                       ('runout_r', 'r outermost (t_stop)'), ('runout_r_end', 'r outermost (end)'), ('H_f', 'H_f (t_stop)')):
            v = [r[q] for r in rr]
            cells = '/'.join('%d' % r['cells_per_Hi'] for r in rr)
            if q.endswith('_end') and any(r.get('remobilised_after_tstop') for r in rr):
                print('| %g | %s | %s | %s | n/a (a run re-mobilised after t_stop) | | |' % (a, lab, cells, ', '.join('%.4f' % x for x in v)))
                continue
            p, ext = rich(*v)
            ptxt = f(p, 2) if math.isfinite(p) else 'n/a (non-monotone)'
            if math.isfinite(p) and p < 0: ptxt += ' (diverging)'
            print('| %g | %s | %s | %s | %s | %s | %s |' % (a, lab, cells, ', '.join('%.4f' % x for x in v), ptxt,
                  f(ext, 4) if math.isfinite(p) and p > 0 else 'n/a', f(v[-1] - ext, 4) if math.isfinite(p) and p > 0 else 'n/a'))

print('\n### Cost (serial, nice 5, shared 2-core machine; user CPU seconds from /usr/bin/time -v)\n')
print('| a | LDOMAIN | level | cells/H_i | steps | avg leaf cells | max leaf cells | user s | wall s | max RSS MB | us CPU / cell-step |')
print('|---|---|---|---|---|---|---|---|---|---|---|')
for r in R:
    print('| %g | %g | %d | %d | %d | %d | %d | %.1f | %.1f | %.0f | %.1f |' % (r['a'], r['ldomain'], r['level'], r['cells_per_Hi'],
          r['steps'], r['avg_cells'], r['max_cells'], r['user_s'], r['wall_s'], r['maxrss_MB'], r['us_per_cell_step']))
