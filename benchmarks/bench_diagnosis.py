"""Diagnosis targets and timings (run by hand; the numbers go to docs/diagnosis.md).

python benchmarks/bench_diagnosis.py [--runs 1000] [--skip-accommodation] [--json F]

1. Robot, case2-disturbed disturbance and noise, mean-value filter, |fhat| evaluated,
   thresholds for 1 false alarm per 100 h calibrated on `runs` fault-free 100-s runs
   (seeds 0..runs-1); false-alarm rate on `runs` other fault-free 100-s runs
   (seeds runs..2 runs-1); the Case 1 step (0.5 at 20 s) in `runs` faulty runs.
   The whole study is timed in-process and on a two-worker local dask cluster
   (identical results are checked).
2. The calibration method where its false-alarm rate is measurable: targets of
   10/h and 100/h, calibrated and validated on separate fault-free runs.
3. Two coupled pendulums (tests/plants.py): each single fault (0.5 N m step)
   isolated, confusion matrix.
4. Accommodation on detection against always-on compensation (interconnect runs).
5. With --packet-channel: the robot over an Exp(1) packet channel (newest), model and
   pole-placement gains for the effective delay, 200 runs per set, Gumbel and GEV tails.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

import ncsftc_control as nc
from ncsftc_control.diagnosis import (
    Diagnoser,
    calibrate_threshold,
    diagnosis_report,
    diagnosis_study,
)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'tests'))


def robot_targets(runs, scheduler=None):
    robot = nc.single_link_robot()
    gains = nc.default_gains(robot)
    t0 = time.perf_counter()
    report, study, cal = diagnosis_report(
        robot, scenario='case2-disturbed', runs=runs, seed=0, far_per_hour=0.01,
        gains=gains, diagnoser=Diagnoser(), scheduler=scheduler,
        network_name='mean')
    wall = time.perf_counter() - t0
    report['wall_s_calibration'] = cal.wall_s
    report['wall_s_study'] = study.wall_s
    return report, wall


def method_check(runs):
    robot = nc.single_link_robot()
    gains = nc.default_gains(robot)
    out = []
    for far in (100.0, 10.0):
        cal = calibrate_threshold(robot, gains=gains, far_per_hour=far,
                                  runs=runs, seed=0, bootstrap=100)
        st = diagnosis_study(robot, threshold=cal, gains=gains, runs=runs,
                             seed=runs, faulty_runs=10, fault_sizes=(0.5,))
        out.append({'target_per_hour': far, 'threshold': cal.threshold.tolist(),
                    'threshold_ci95': cal.ci95.tolist(), 'method': cal.method,
                    'measured_per_hour': st.false_alarm_rate_per_hour,
                    'ci95': list(st.false_alarm_ci95),
                    'alarms': st.false_alarm_runs, 'runs': st.fault_free_runs})
    return out


def pendulums(cal_runs, faulty_runs):
    from plants import two_pendulums
    model = two_pendulums()
    gains = nc.design_pole_placement(model)
    dg = Diagnoser(isolation_delay=1.0)
    t0 = time.perf_counter()
    cal = calibrate_threshold(model, gains=gains, far_per_hour=0.01,
                              runs=cal_runs, seed=0, diagnoser=dg,
                              bootstrap=100)
    st = diagnosis_study(model, threshold=cal, gains=gains, runs=cal_runs,
                         seed=cal_runs, faulty_runs=faulty_runs,
                         fault_sizes=(0.5,), diagnoser=dg)
    return {'threshold': cal.threshold.tolist(),
            'threshold_ci95': cal.ci95.tolist(),
            'false_alarm_rate_per_hour': st.false_alarm_rate_per_hour,
            'false_alarm_ci95': list(st.false_alarm_ci95),
            'faults': st.faults, 'confusion': st.confusion,
            'wall_s': time.perf_counter() - t0}


def packet_channel(runs):
    """Exp(1) packet channel (newest), model and gains for its effective delay."""
    from ncsftc_control.network import network_spec
    model = nc.single_link_robot(lam=8.13)   # fitted effective rate, docs/network.md
    gains = nc.design_pole_placement(model)
    net = network_spec('exp', 1.0, protocol='newest')
    out = {}
    for tail in ('gumbel', 'gev'):
        cal = calibrate_threshold(model, gains=gains, far_per_hour=0.01,
                                  runs=runs, seed=0, network=net,
                                  bootstrap=100, tail=tail)
        st = diagnosis_study(model, threshold=cal, gains=gains, runs=runs,
                             seed=runs, faulty_runs=runs, fault_sizes=(0.5,),
                             network=net)
        f = st.faults[0]
        out[tail] = {'threshold': cal.threshold.tolist(),
                     'threshold_ci95': cal.ci95.tolist(),
                     'false_alarm_rate_per_hour': st.false_alarm_rate_per_hour,
                     'false_alarm_ci95': list(st.false_alarm_ci95),
                     'false_alarm_runs': st.false_alarm_runs,
                     'detection_probability': f['detection_probability'],
                     'detection_ci95': f['detection_ci95'],
                     'early_alarms': f['early_alarms'],
                     'detection_time_s': f['detection_time_s']}
    mf = calibrate_threshold(model, gains=gains, far_per_hour=0.01, runs=runs,
                             seed=0, bootstrap=0)
    out['threshold_over_the_filter'] = mf.threshold.tolist()
    return out


def accommodation():
    import control as ct

    from ncsftc_control.diagnosis import (
        Decision,
        create_accommodating_ftc_iosystem,
    )
    robot = nc.single_link_robot()
    gains = nc.default_gains(robot)
    dt = 0.01
    T = np.arange(0, 60.0 + dt / 2, dt)
    rows = []
    for label, tau in (('always on', None), ('on detection, tau 0.11', 0.11),
                       ('on detection, tau 0.03 (false alarms)', 0.03)):
        for scen, fault in (('case1', nc.case1()), ('nofault', nc.no_fault())):
            outs = ['y[0]', 'yd[0]']
            ctrl = None
            if tau is not None:
                ctrl = create_accommodating_ftc_iosystem(robot, gains,
                                                         Decision(tau), dt=dt)
                outs += ['alarm[0]', 'isolated']
            cl = nc.create_ncs_iosystem(robot, gains=gains, dt=dt,
                                        scenario='case2-disturbed',
                                        fault=fault, controller=ctrl,
                                        outputs=outs)
            r = ct.input_output_response(cl, T, 0, 0)
            e = r.outputs[0] - r.outputs[1]
            first = None
            if tau is not None and r.outputs[2].any():
                first = float(T[np.argmax(r.outputs[2] > 0.5)])
            rows.append({'compensation': label, 'fault': scen,
                         'rms_5_20': float(np.sqrt(np.mean(
                             e[(T >= 5) & (T < 20)] ** 2))),
                         'rms_25_50': float(np.sqrt(np.mean(
                             e[(T >= 25) & (T < 50)] ** 2))),
                         'first_alarm_s': first})
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--runs', type=int, default=1000)
    ap.add_argument('--skip-accommodation', action='store_true')
    ap.add_argument('--skip-dask', action='store_true')
    ap.add_argument('--packet-channel', action='store_true',
                    help='also calibrate and measure over an Exp(1) channel')
    ap.add_argument('--json', default=None)
    args = ap.parse_args()
    out = {'load_average_start': os.getloadavg()}
    report, wall = robot_targets(args.runs)
    out['robot'] = {k: report[k] for k in (
        'threshold', 'threshold_ci95', 'threshold_method',
        'false_alarm_rate_per_hour', 'detection_probability',
        'detection_probability_ci95', 'detection_time_s', 'confusion',
        'seeds', 'wall_s_calibration', 'wall_s_study')}
    out['robot']['wall_s_local'] = wall
    print(json.dumps(out['robot'], indent=1))
    if not args.skip_dask:
        try:
            import distributed
        except ImportError:
            distributed = None
        if distributed is not None:
            with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                          processes=True, host='127.0.0.1',
                                          dashboard_address=None) as cluster:
                rep2, wall2 = robot_targets(args.runs,
                                            cluster.scheduler_address)
            same = all(json.dumps(rep2[k], sort_keys=True) ==
                       json.dumps(report[k], sort_keys=True)
                       for k in ('threshold', 'threshold_ci95', 'faults',
                                 'false_alarm_rate_per_hour', 'confusion',
                                 'roc'))
            out['robot']['wall_s_dask_2_workers'] = wall2
            out['robot']['dask_identical'] = same
            print(f'dask: {wall2:.1f} s, identical: {same}')
    out['method_check'] = method_check(args.runs // 2)
    print(json.dumps(out['method_check'], indent=1))
    out['pendulums'] = pendulums(max(100, args.runs // 5), args.runs // 2)
    print(json.dumps({k: out['pendulums'][k] for k in (
        'threshold', 'confusion', 'wall_s')}, indent=1))
    for f in out['pendulums']['faults']:
        print(f['channel'], f['size'], f['detection_probability'],
              f['correct_isolation'], f['detection_time_s'])
    if args.packet_channel:
        out['packet_channel'] = packet_channel(200)
        print(json.dumps(out['packet_channel'], indent=1))
    if not args.skip_accommodation:
        out['accommodation'] = accommodation()
        for row in out['accommodation']:
            print(row)
    out['load_average_end'] = os.getloadavg()
    print('load average', out['load_average_start'], out['load_average_end'])
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump(out, fh, indent=1, default=float)


if __name__ == '__main__':
    main()
