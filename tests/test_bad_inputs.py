"""A campaign of bad inputs over the API and the command line.

Every case is an input a user could plausibly give by mistake.  API cases
assert the exception type and the words that name the argument (and what was
expected); command-line cases assert exit status 2, a single line on stderr,
no traceback, and that nothing was written.
"""

import dataclasses
import json
import os

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control import network
from ncsftc_control.actuators import create_allocation_iosystem
from ncsftc_control.blocks import faults, scenarios
from ncsftc_control.blocks.controllers import create_pi_ftc_iosystem
from ncsftc_control.cli import _Outputs, _write_json, main
from ncsftc_control.design import fault_dc_gain, regulator_feedforward
from ncsftc_control.design.baseline import design_adaptive_observer, design_pi_tracking
from ncsftc_control.design.lmi import certify_decay_rate, design_lmi
from ncsftc_control.diagnosis import create_evaluator_iosystem, fault_signature
from ncsftc_control.loop.batch import simulate_batch, simulate_interconnect
from ncsftc_control.loop.metrics import tracking_rms
from ncsftc_control.loop.simulation import run_scenario, time_vector
from ncsftc_control.loop.tasks import run_tasks
from ncsftc_control.network.delaymodels import create_delay_model_iosystem, effective_delay_samples

ROBOT = nc.single_link_robot()
GAINS = nc.design_pole_placement(ROBOT)


def _loop(dt=0, **kw):
    return nc.create_ncs_iosystem(ROBOT, gains=GAINS, dt=dt, **kw)


_CACHE = {}


def cl(dt=0):
    """The robot's loop (cached: building it is the slow part of a case)."""
    if dt not in _CACHE:
        _CACHE[dt] = _loop(dt)
    return _CACHE[dt]


def bad_gains(**fields):
    return dataclasses.replace(GAINS, **fields)


def nan_like(a):
    out = np.array(a, dtype=float)
    out.flat[0] = np.nan
    return out


aug = ROBOT.augmented()
NB, M, P, L = aug.nbar, ROBOT.m, ROBOT.p, ROBOT.l

# (id, call, exception type, regex naming the argument)
API_CASES = [
    # --- time vectors: one check for every simulation entry point --------
    ('T-nan', lambda: nc.simulate(cl(), [0, np.nan, 2]), ValueError,
     r'T must have finite entries; received nan at index 1'),
    ('T-inf', lambda: nc.simulate(cl(), [0, 1, np.inf]), ValueError,
     r'T must have finite entries'),
    ('T-decreasing', lambda: nc.simulate(cl(), [0, 2, 1]), ValueError,
     r'T must be strictly increasing; received T\[1\]=2\.0 followed by'),
    ('T-repeated', lambda: nc.simulate(cl(), [0, 1, 1, 2]), ValueError,
     r'T must be strictly increasing'),
    ('T-single', lambda: nc.simulate(cl(), [0.0]), ValueError,
     r'T must have at least 2 samples'),
    ('T-empty', lambda: nc.simulate(cl(), []), ValueError,
     r'T must have at least 2 samples'),
    ('T-2d', lambda: nc.simulate(cl(), np.zeros((2, 3))), ValueError,
     r'T must be a 1-D array of times; received shape \(2, 3\)'),
    ('T-str', lambda: nc.simulate(cl(), ['a', 'b']), TypeError,
     r'T must be a 1-D array of times'),
    ('T-step-not-dt', lambda: nc.simulate(cl(0.01), np.arange(5) * 0.015),
     ValueError, r"T must be evenly spaced with the sampled system's step "
     r"dt=0\.01.*0\.015"),
    ('T-uneven-sampled', lambda: nc.simulate(cl(0.01), [0, 0.01, 0.03]),
     ValueError, r'T must be evenly spaced'),
    ('T-python-control-engine', lambda: nc.simulate(cl(), [1, 0],
                                                    engine='python-control'),
     ValueError, r'T must be strictly increasing'),
    ('time_vector-nan', lambda: time_vector(np.nan, 0.01), ValueError,
     r'duration must be finite'),
    ('time_vector-negative', lambda: time_vector(-1, 0.01), ValueError,
     r'duration must be > 0'),
    ('time_vector-step0', lambda: time_vector(1, 0), ValueError,
     r'step must be > 0'),
    ('time_vector-not-multiple', lambda: time_vector(1.005, 0.01), ValueError,
     r'duration must be a positive multiple of the step 0\.01'),
    ('time_vector-shorter-than-step', lambda: time_vector(0.001, 0.01),
     ValueError, r'duration must be a positive multiple'),
    ('run_scenario-duration-nan', lambda: run_scenario(
        model=ROBOT, gains=GAINS, duration=np.nan), ValueError,
     r'duration must be finite'),
    ('run_scenario-duration-not-multiple', lambda: run_scenario(
        model=ROBOT, gains=GAINS, duration=1.005, dt=0.01), ValueError,
     r'duration must be a positive multiple of the step 0\.01'),
    ('run_scenario-step0', lambda: run_scenario(model=ROBOT, gains=GAINS,
                                                duration=1, step=0),
     ValueError, r'step must be > 0'),
    ('batch-duration-negative', lambda: simulate_batch(
        ROBOT, gains=GAINS, duration=-1), ValueError, r'duration must be > 0'),
    ('interconnect-duration-not-multiple', lambda: simulate_interconnect(
        ROBOT, gains=GAINS, duration=1.005), ValueError,
     r'duration must be a positive multiple'),
    # --- the other arguments of simulate ---------------------------------
    ('X0-nan', lambda: nc.simulate(cl(), [0, 1], X0=np.full(cl().nstates,
                                                             np.nan)),
     ValueError, r"X0 must have finite entries; received nan for the state"),
    ('X0-size', lambda: nc.simulate(cl(), [0, 1], X0=[1, 2, 3]), ValueError,
     r'X0 must have \d+ entries \(one per state'),
    ('X0-str', lambda: nc.simulate(cl(), [0, 1], X0='zero'), TypeError,
     r'X0 must be a number or an array'),
    ('U-shape', lambda: nc.simulate(_loop(inputs='fault'), [0, 1, 2],
                                    U=np.zeros((2, 3))), ValueError,
     r'U must have shape \(1, 3\)'),
    ('U-nan', lambda: nc.simulate(_loop(inputs='fault'), [0, 1],
                                  U=[np.nan, 0.0]), ValueError,
     r'U must have finite entries'),
    ('run_scenario-compensation', lambda: run_scenario(
        model=ROBOT, gains=GAINS, duration=0.1, compensation='no'), TypeError,
     r"compensation must be True or False; received 'no'"),
    ('run_scenario-seed', lambda: run_scenario(model=ROBOT, gains=GAINS,
                                               duration=0.1, seed=-1),
     ValueError, r'seed must be >= 0'),
    ('run_scenario-max_step', lambda: run_scenario(
        model=ROBOT, gains=GAINS, duration=0.1, max_step=-1), ValueError,
     r'max_step must be > 0'),
    ('ncs-tau1-not-multiple', lambda: nc.create_ncs_iosystem(
        ROBOT, gains=GAINS, dt=0.01, tau1=0.015), ValueError,
     r'tau1 must be a positive integer multiple of dt=0\.01'),
    ('ncs-inputs', lambda: nc.create_ncs_iosystem(ROBOT, gains=GAINS,
                                                  inputs='bogus'),
     ValueError, r"inputs: 'bogus' .* is not an exogenous signal of the loop"),
    ('ncs-outputs', lambda: nc.create_ncs_iosystem(ROBOT, gains=GAINS,
                                                   outputs=['nope[0]']),
     ValueError, r"outputs \['nope\[0\]'\] are not signals of the loop"),
    ('ncs-disturbance-length', lambda: nc.create_ncs_iosystem(
        ROBOT, gains=GAINS, disturbance=lambda t: np.zeros(3)), ValueError,
     r'disturbance must give 4 values per time'),
    ('batch-chunk', lambda: simulate_batch(ROBOT, gains=GAINS, duration=0.1,
                                           chunk_size=0),
     ValueError, r'chunk_size must be > 0'),
    ('batch-seed-fraction', lambda: simulate_batch(ROBOT, gains=GAINS,
                                                   duration=0.1, seed=1.5),
     ValueError, r'seed must be an integer; received 1\.5'),
    ('batch-fault-name', lambda: simulate_batch(ROBOT, gains=GAINS,
                                                duration=0.1, fault='storm'),
     ValueError, r"fault must be one of .*received 'storm'"),
    ('rtol-negative', lambda: nc.simulate(cl(), [0, 1], rtol=-1), ValueError,
     r'rtol must be > 0'),
    ('max_step-zero', lambda: nc.simulate(cl(), [0, 1], max_step=0),
     ValueError, r'max_step must be > 0'),
    ('atol-nan', lambda: nc.simulate(cl(), [0, 1], atol=np.nan), ValueError,
     r'atol must be finite'),
    ('engine', lambda: nc.simulate(cl(), [0, 1], engine='numba'), ValueError,
     r"engine must be 'fast' or 'python-control'"),
    ('breaks-nan', lambda: nc.simulate(cl(), [0, 1], breaks=[np.nan]),
     ValueError, r'breaks must be finite times'),
    ('sys-not-system', lambda: nc.simulate('loop', [0, 1]), TypeError,
     r'sys must be a python-control system; received str'),
    ('solve_ivp_kwargs-str', lambda: nc.simulate(cl(), [0, 1],
                                                 solve_ivp_kwargs='fast'),
     TypeError, r'solve_ivp_kwargs must be a dict'),
    ('method-unknown', lambda: nc.simulate(cl(), [0, 1], method='RK99'),
     ValueError, r'method must be one of'),
    # --- timebases ---------------------------------------------------------
    ('plant-dt-None', lambda: nc.create_plant_iosystem(ROBOT, dt=None),
     ValueError, r'dt must be 0 .* for the plant block, which has a state; '
     r'dt=None .* only by the static blocks \(ftc, fault, reference'),
    ('plant-dt-True', lambda: nc.create_plant_iosystem(ROBOT, dt=True),
     TypeError, r'dt must be 0 \(continuous time\) or a sample time > 0; '
     r'received the boolean True'),
    ('plant-dt-False', lambda: nc.create_plant_iosystem(ROBOT, dt=False),
     TypeError, r'dt must be .* received the boolean False'),
    ('plant-dt-negative', lambda: nc.create_plant_iosystem(ROBOT, dt=-0.01),
     ValueError, r'dt must be >= 0'),
    ('plant-dt-nan', lambda: nc.create_plant_iosystem(ROBOT, dt=np.nan),
     ValueError, r'dt must be finite'),
    ('plant-dt-str', lambda: nc.create_plant_iosystem(ROBOT, dt='0.01'),
     TypeError, r'dt must be a real number'),
    ('delay-dt-None', lambda: nc.create_delay_iosystem(ROBOT, dt=None),
     ValueError, r'for the delay block, which has a state'),
    ('delay-dt-True', lambda: nc.create_delay_iosystem(ROBOT, dt=True),
     TypeError, r'received the boolean True'),
    ('observer-dt-None', lambda: nc.create_learning_observer_iosystem(
        ROBOT, GAINS.L, GAINS.K1, GAINS.K2, GAINS.tau1, dt=None), ValueError,
     r'for the learning observer block, which has a state'),
    ('adaptive-dt-None', lambda: nc.create_adaptive_observer_iosystem(
        ROBOT, GAINS.L, np.eye(L), np.ones((L, P)), 1.0, dt=None), ValueError,
     r'for the adaptive observer block, which has a state'),
    ('pi-dt-None', lambda: nc.create_pi_ftc_iosystem(
        ROBOT, np.zeros((M, NB)), np.zeros((M, 1)), GAINS.L3, dt=None),
     ValueError, r'for the PI law block, which has a state'),
    ('delay-model-dt-None', lambda: create_delay_model_iosystem(ROBOT, dt=None),
     ValueError, r'for the delay model block, which has a state'),
    ('evaluator-dt-None', lambda: create_evaluator_iosystem(dt=None),
     ValueError, r'for the evaluator block, which has a state'),
    ('signature-dt-True', lambda: fault_signature(ROBOT, GAINS, dt=True),
     TypeError, r'received the boolean True'),
    ('ftc-dt-True', lambda: nc.create_ftc_iosystem(ROBOT, GAINS.L2, GAINS.L3,
                                                   dt=True),
     TypeError, r'received the boolean True'),
    ('fault-dt-True', lambda: nc.create_fault_iosystem(1, dt=True), TypeError,
     r'received the boolean True'),
    ('reference-dt-True', lambda: nc.create_reference_iosystem(dt=True),
     TypeError, r'received the boolean True'),
    ('ncs-dt-True', lambda: nc.create_ncs_iosystem(ROBOT, gains=GAINS,
                                                   dt=True),
     TypeError, r'received the boolean True'),
    ('run_scenario-dt-True', lambda: run_scenario(model=ROBOT, gains=GAINS,
                                                  duration=1, dt=True),
     TypeError, r'received the boolean True'),
    ('batch-dt-zero', lambda: simulate_batch(ROBOT, gains=GAINS, dt=0),
     ValueError, r'dt must be > 0'),
    ('batch-dt-True', lambda: simulate_batch(ROBOT, gains=GAINS, dt=True),
     TypeError, r'dt must be a real number'),
    ('observer-tau1-not-multiple', lambda: nc.create_learning_observer_iosystem(
        ROBOT, GAINS.L, GAINS.K1, GAINS.K2, 0.01, dt=0.003), ValueError,
     r'tau1 must be a positive integer multiple of dt=0\.003'),
    # --- run-time parameters: checked where construction arguments are ---
    ('params-delay_lam-negative', lambda: nc.simulate(
        cl(), [0, 1], params={'delay_lam': -5}), ValueError,
     r"params\['delay_lam'\] \(block 'delay'\) must be > 0; received -5"),
    ('params-delay_lam-nan', lambda: nc.simulate(
        cl(), [0, 1], params={'delay_lam': np.nan}), ValueError,
     r"params\['delay_lam'\] .* must be finite"),
    ('params-delay_lam-str', lambda: nc.simulate(
        cl(), [0, 1], params={'delay_lam': 'fast'}), TypeError,
     r"params\['delay_lam'\] .* must be a real number"),
    ('params-bound-negative', lambda: nc.simulate(
        cl(), [0, 1], params={'plant_divergence_bound': -1}), ValueError,
     r"params\['plant_divergence_bound'\] .* must be > 0; received -1"),
    ('params-bound-nan', lambda: nc.simulate(
        cl(0.01), [0, 0.01], params={'plant_divergence_bound': np.nan}),
     ValueError, r"params\['plant_divergence_bound'\] .* must be finite"),
    ('params-bound-zero', lambda: nc.simulate(
        cl(), [0, 1], params={'plant_divergence_bound': 0}), ValueError,
     r"plant_divergence_bound'\] .* must be > 0"),
    ('params-obs_L-shape', lambda: nc.simulate(
        cl(), [0, 1], params={'obs_L': np.zeros((2, 2))}), ValueError,
     rf"params\['obs_L'\] .* must have shape \({NB}, {P}\)"),
    ('params-obs_K2-nan', lambda: nc.simulate(
        cl(0.01), [0, 0.01], params={'obs_K2': nan_like(GAINS.K2)}),
     ValueError, r"params\['obs_K2'\] .* must have finite entries"),
    ('params-ftc_L2-shape', lambda: nc.simulate(
        cl(), [0, 1], params={'ftc_L2': np.zeros((1, 1))}), ValueError,
     rf"params\['ftc_L2'\] \(block 'ftc'\) must have shape \({M}, {NB}\)"),
    ('params-ftc_D-nan', lambda: nc.simulate(
        cl(), [0, 1], params={'ftc_D': nan_like(GAINS.D)}), ValueError,
     r"params\['ftc_D'\] .* must have finite entries"),
    ('params-fault_scale-inf', lambda: nc.simulate(
        cl(), [0, 1], params={'fault_scale': np.inf}), ValueError,
     r"params\['fault_scale'\] .* must be finite"),
    ('params-unknown-key', lambda: nc.simulate(
        cl(), [0, 1], params={'delay_lamda': 2.0}), ValueError,
     r"params has the key 'delay_lamda', which no block of 'ncs' reads "
     r"\(did you mean 'delay_lam'\?\)"),
    ('params-not-dict', lambda: nc.simulate(cl(), [0, 1],
                                            params=[('delay_lam', 1)]),
     TypeError, r'params must be a dict of run-time parameters'),
    ('params-key-not-str', lambda: nc.simulate(cl(), [0, 1], params={1: 2}),
     TypeError, r'params keys must be str'),
    ('params-sys-params-edited', lambda: nc.simulate(
        _edited(cl(), 'delay', 'delay_lam', -1.0), [0, 1]), ValueError,
     r"the parameter 'delay_lam' \(block 'delay'\) must be > 0"),
    ('factory-params-delay', lambda: nc.create_delay_iosystem(
        ROBOT, params={'delay_lam': -1}), ValueError,
     r"params\['delay_lam'\] must be > 0"),
    ('factory-params-plant', lambda: nc.create_plant_iosystem(
        ROBOT, params={'plant_divergence_bound': np.nan}), ValueError,
     r"params\['plant_divergence_bound'\] must be finite"),
    ('factory-params-unknown', lambda: nc.create_plant_iosystem(
        ROBOT, params={'bound': 1.0}), ValueError,
     r"the plant block has no run-time parameter 'bound'; its parameters "
     r"are \['plant_divergence_bound'\]"),
    ('factory-params-ftc', lambda: nc.create_ftc_iosystem(
        ROBOT, GAINS.L2, GAINS.L3, params={'ftc_L3': np.zeros((3, 3))}),
     ValueError, rf"params\['ftc_L3'\] must have shape \({M}, {L}\)"),
    ('factory-params-reference', lambda: nc.create_reference_iosystem(
        params={'w0': 1}), ValueError,
     r"the reference block has no run-time parameter 'w0'"),
    ('factory-params-fault', lambda: nc.create_fault_iosystem(
        1, params={'fault_scale': np.inf}), ValueError,
     r"params\['fault_scale'\] must be finite"),
    ('factory-params-adaptive', lambda: nc.create_adaptive_observer_iosystem(
        ROBOT, GAINS.L, np.eye(L), np.ones((L, P)), 1.0,
        params={'aobs_sigma': -1}), ValueError,
     r"params\['aobs_sigma'\] must be > 0"),
    ('factory-params-pi', lambda: nc.create_pi_ftc_iosystem(
        ROBOT, np.zeros((M, NB)), np.zeros((M, 1)), GAINS.L3,
        params={'pi_Kp': np.zeros((2, 2))}), ValueError,
     rf"params\['pi_Kp'\] must have shape \({M}, {NB}\)"),
    ('factory-params-not-dict', lambda: nc.create_delay_iosystem(
        ROBOT, params=3), TypeError, r'params must be a dict'),
    ('interconnect-bound-negative', lambda: simulate_interconnect(
        ROBOT, gains=GAINS, duration=0.1, divergence_bound=-1), ValueError,
     r"plant_divergence_bound'\] .* must be > 0"),
    ('batch-bound-nan', lambda: simulate_batch(
        ROBOT, gains=GAINS, duration=0.1, divergence_bound=np.nan),
     ValueError, r'divergence_bound must be finite'),
    ('plant-bound-negative', lambda: nc.create_plant_iosystem(
        ROBOT, divergence_bound=-1), ValueError,
     r'divergence_bound must be > 0'),
    # --- NaN gains: refused before any simulation ------------------------
    ('run_scenario-gains-nan', lambda: run_scenario(
        model=ROBOT, gains=bad_gains(L2=nan_like(GAINS.L2)), duration=1),
     ValueError, r'LoopGains\.L2 must be finite'),
    ('batch-gains-nan', lambda: simulate_batch(
        ROBOT, gains=bad_gains(L=nan_like(GAINS.L)), duration=0.1),
     ValueError, r'LoopGains\.L must be finite'),
    ('interconnect-gains-inf', lambda: simulate_interconnect(
        ROBOT, gains=bad_gains(K2=GAINS.K2 * np.inf), duration=0.1),
     ValueError, r'LoopGains\.K2 must be finite'),
    # --- block constructors -------------------------------------------------
    ('plant-model-str', lambda: nc.create_plant_iosystem('robot'), TypeError,
     r'model must be an NCSModel'),
    ('plant-inputs-count', lambda: nc.create_plant_iosystem(
        ROBOT, inputs=['a', 'b', 'c']), ValueError, r'inputs must list 2 labels'),
    ('plant-kwarg', lambda: nc.create_plant_iosystem(ROBOT, bound=3),
     TypeError, r'unrecognized keywords: bound'),
    ('delay-lam-negative', lambda: nc.create_delay_iosystem(ROBOT, lam=-1),
     ValueError, r'lam must be > 0'),
    ('delay-lam-nan', lambda: nc.create_delay_iosystem(ROBOT, lam=np.nan),
     ValueError, r'lam must be finite'),
    ('observer-L-shape', lambda: nc.create_learning_observer_iosystem(
        ROBOT, np.zeros((2, 2)), GAINS.K1, GAINS.K2, GAINS.tau1), ValueError,
     rf'L must have shape \({NB}, {P}\)'),
    ('observer-tau1-zero', lambda: nc.create_learning_observer_iosystem(
        ROBOT, GAINS.L, GAINS.K1, GAINS.K2, 0.0), ValueError,
     r'tau1 must be > 0'),
    ('observer-innovation', lambda: nc.create_learning_observer_iosystem(
        ROBOT, GAINS.L, GAINS.K1, GAINS.K2, GAINS.tau1, innovation='fast'),
     ValueError, r"innovation must be 'held' or 'continuous'"),
    ('observer-K1-continuous', lambda: nc.create_learning_observer_iosystem(
        ROBOT, GAINS.L, 0.5 * np.eye(L), GAINS.K2, GAINS.tau1), ValueError,
     r'K1 must be the identity in continuous time'),
    ('adaptive-Gamma-not-spd', lambda: nc.create_adaptive_observer_iosystem(
        ROBOT, GAINS.L, -np.eye(L), np.ones((L, P)), 1.0), ValueError,
     r'Gamma must be symmetric positive definite'),
    ('adaptive-sigma-zero', lambda: nc.create_adaptive_observer_iosystem(
        ROBOT, GAINS.L, np.eye(L), np.ones((L, P)), 0.0), ValueError,
     r'sigma must be > 0'),
    ('ftc-L2-shape', lambda: nc.create_ftc_iosystem(ROBOT, np.zeros((1, 2)),
                                                    GAINS.L3),
     ValueError, rf'L2 must have shape \({M}, {NB}\)'),
    ('ftc-L3-nan', lambda: nc.create_ftc_iosystem(ROBOT, GAINS.L2,
                                                  nan_like(GAINS.L3)),
     ValueError, r'L3 must have finite entries'),
    ('pi-tracked-range', lambda: nc.create_pi_ftc_iosystem(
        ROBOT, np.zeros((M, NB)), np.zeros((M, 1)), GAINS.L3, tracked=[7]),
     ValueError, rf'tracked must list output indices in \[0, {P}\)'),
    ('fault-l-zero', lambda: nc.create_fault_iosystem(0), ValueError,
     r'l must be > 0'),
    ('fault-count', lambda: nc.create_fault_iosystem(
        2, [faults.case1()] * 3), ValueError,
     r'fault must give 2 profiles \(one per fault channel\); received 3'),
    ('fault-profile-type', lambda: nc.create_fault_iosystem(1, [0.5]),
     TypeError, r'fault\[0\] must be a FaultProfile'),
    ('fault-disturbance-not-callable', lambda: nc.create_fault_iosystem(
        1, disturbance=3.0), TypeError, r'disturbance must be callable'),
    ('fault-inputs', lambda: nc.create_fault_iosystem(1, inputs=2),
     ValueError, r'inputs must be None or 0'),
    ('reference-S-shape', lambda: nc.create_reference_iosystem(
        S=np.zeros((2, 3))), ValueError, r'S must be square'),
    ('reference-inputs', lambda: nc.create_reference_iosystem(inputs=3),
     ValueError, r'inputs must be None or 0'),
    ('ncs-gains-str', lambda: nc.create_ncs_iosystem(ROBOT, gains='lmi'),
     ValueError, r"gains must be a LoopGains, None or 'pole placement'"),
    ('ncs-plant-type', lambda: nc.create_ncs_iosystem(ROBOT, gains=GAINS,
                                                      plant=5),
     TypeError, r'plant must be a python-control system; received int'),
    ('ncs-kwarg', lambda: nc.create_ncs_iosystem(ROBOT, gains=GAINS, dtt=0),
     TypeError, r'unrecognized keywords: dtt'),
    ('run_scenario-scenario', lambda: run_scenario('storm', model=ROBOT,
                                                   gains=GAINS),
     ValueError, r"scenario must be one of .*received 'storm'"),
    ('batch-store', lambda: simulate_batch(ROBOT, gains=GAINS, duration=0.1,
                                           store=('x',)),
     ValueError, r"store must list names of .*received 'x'"),
    ('batch-runs-zero', lambda: simulate_batch(ROBOT, gains=GAINS, runs=0),
     ValueError, r'runs must be > 0'),
    ('batch-runs-negative-index', lambda: simulate_batch(
        ROBOT, gains=GAINS, runs=[-1]), ValueError,
     r'runs must be a positive count or a 1-D sequence'),
    ('batch-gains-type', lambda: simulate_batch(ROBOT, gains={'L': 1}),
     TypeError, r'gains must be a LoopGains or None'),
    # --- models ----------------------------------------------------------------
    ('model-A-square', lambda: nc.NCSModel(np.zeros((2, 3)), ROBOT.B, ROBOT.C,
                                           ROBOT.E),
     ValueError, r'A must be square'),
    ('model-B-rows', lambda: nc.NCSModel(ROBOT.A, np.zeros((3, 1)), ROBOT.C,
                                         ROBOT.E),
     ValueError, r'B must have shape'),
    ('model-A-nan', lambda: nc.NCSModel(nan_like(ROBOT.A), ROBOT.B, ROBOT.C,
                                        ROBOT.E),
     ValueError, r'A must have finite entries'),
    ('model-lam-negative', lambda: nc.NCSModel(ROBOT.A, ROBOT.B, ROBOT.C,
                                               ROBOT.E, lam=-1),
     ValueError, r'lam must be > 0'),
    ('model-g-not-callable', lambda: nc.NCSModel(ROBOT.A, ROBOT.B, ROBOT.C,
                                                 ROBOT.E, g=3),
     TypeError, r'g must be a callable g\(t, x\)'),
    # --- network specifications -----------------------------------------------
    ('network-name', lambda: network.network_spec('wifi'), ValueError,
     r"network must be one of \[.*\]; received 'wifi'"),
    ('network-mean-delay', lambda: network.network_spec('exp', -1.0),
     ValueError, r'mean_delay must be > 0; received -1'),
    ('network-h-zero', lambda: network.NetworkSpec(h=0), ValueError,
     r'h must be > 0'),
    ('network-protocol', lambda: network.NetworkSpec(protocol='oldest'),
     ValueError, r'protocol must be'),
    ('network-delay-type', lambda: network.NetworkSpec(delay=0.5), TypeError,
     r'delay must be a DelayDistribution'),
    ('network-exponential-rate', lambda: network.Exponential(-2.0),
     ValueError, r'rate must be > 0'),
    ('network-uniform-order', lambda: network.Uniform(2.0, 1.0), ValueError,
     r'high must be > low=2\.0; received 1\.0'),
    ('network-bernoulli-p', lambda: network.BernoulliLoss(1.5), ValueError,
     r'p must be a probability in \[0, 1\]; received 1\.5'),
    ('network-h-not-multiple-of-dt', lambda: simulate_batch(
        ROBOT, gains=GAINS, network=network.NetworkSpec(h=0.015), dt=0.01,
        duration=0.1), ValueError, r'h must be a positive integer multiple of '
     r'dt=0\.01'),
    # --- fault profiles -------------------------------------------------------
    ('step-time-nan', lambda: faults.Step(np.nan, 1.0), ValueError,
     r'time must be finite'),
    ('step-value-str', lambda: faults.Step(1.0, 'big'), TypeError,
     r'value must be a real number'),
    ('ramp-stop-before-start', lambda: faults.Ramp(5.0, 1.0, stop=2.0),
     ValueError, r'stop must be > start=5\.0; received 2\.0'),
    ('sinusoid-omega-nan', lambda: faults.Sinusoid(1.0, np.nan), ValueError,
     r'omega must be finite'),
    ('intermittent-duty', lambda: faults.Intermittent(0.0, 1.0, 1.5, 1.0),
     ValueError, r'duty must be in \(0, 1\]; received 1\.5'),
    ('exponential-rate', lambda: faults.ExponentialApproach(0.0, 1.0, -1.0),
     ValueError, r'rate must be > 0'),
    ('noise-std-negative', lambda: faults.GaussianNoise(-1.0, 0.01),
     ValueError, r'std must be >= 0'),
    ('scenario-exogenous-name', lambda: scenarios.scenario_exogenous(ROBOT, 'storm'),
     ValueError, r"scenario must be one of .*'storm'"),
    # --- design functions (their obvious arguments) --------------------------
    ('pole-placement-tau1', lambda: nc.design_pole_placement(ROBOT, tau1=0),
     ValueError, r'tau1 must be > 0'),
    ('pole-placement-model', lambda: nc.design_pole_placement('robot'),
     TypeError, r'model must be an NCSModel'),
    ('pole-placement-kwarg', lambda: nc.design_pole_placement(ROBOT, tau=1),
     TypeError, r'unrecognized keywords: tau'),
    ('pole-placement-observer-poles', lambda: nc.design_pole_placement(
        ROBOT, observer_poles=[-1.0]), ValueError,
     r'observer_poles must list 6 poles; received 1'),
    ('pole-placement-controller-poles', lambda: nc.design_pole_placement(
        ROBOT, controller_poles=[1.0, -2, -3, -4, -5]), ValueError,
     r'controller_poles must lie in the open left half plane'),
    ('lmi-controller-alpha-nan', lambda: design_lmi(ROBOT, controller_alpha=np.nan),
     ValueError, r'controller_alpha must be finite; received nan'),
    ('lmi-observer-alpha-negative', lambda: design_lmi(ROBOT, observer_alpha=-1),
     ValueError, r'observer_alpha must be >= 0; received -1'),
    ('lmi-controller-region-disk', lambda: design_lmi(
        ROBOT, controller_region=('disk', 1.0)), ValueError,
     r"controller_region\['disk'\] must be \(center, radius\)"),
    ('lmi-observer-region-kind', lambda: design_lmi(ROBOT, observer_region=5),
     TypeError, r'observer_region must be None, \(.disk.'),
    ('loop-compensation-none', lambda: nc.create_ncs_iosystem(
        ROBOT, gains=GAINS, compensation=None), TypeError,
     r'compensation must be True or False; received None'),
    ('batch-progress', lambda: simulate_batch(ROBOT, gains=GAINS, duration=0.1,
                                              progress=5), TypeError,
     r'progress must be None or a callable .*received 5'),
    ('pole-placement-D-shape', lambda: nc.design_pole_placement(
        ROBOT, D=np.zeros((3, 3))), ValueError,
     rf'D must have shape \({M}, {P}\); received shape \(3, 3\)'),
    ('feedforward-outputs', lambda: regulator_feedforward(
        ROBOT, GAINS.L2, GAINS.S, GAINS.Q, outputs=[7]), ValueError,
     rf'outputs must list output indices in \[0, {P}\)'),
    ('dc-gain-singular', lambda: fault_dc_gain(
        ROBOT, GAINS.L, np.eye(L), np.zeros((L, P)), 0.01), ValueError,
     r'fault_dc_gain: the learning loop I - K1 \+ K2 G is singular'),
    ('certify-solver', lambda: certify_decay_rate(-np.eye(2), 0.5,
                                                  solver='BOGUS'),
     ValueError, r"solver must be one of .*received 'BOGUS'"),
    ('model-gamma-without-g', lambda: nc.NCSModel(ROBOT.A, ROBOT.B, ROBOT.C,
                                                  ROBOT.E, gamma=1.0),
     ValueError, r'gamma must be 0 when g is omitted'),
    ('lmi-tau1-str', lambda: design_lmi(ROBOT, tau1='0.01'), TypeError,
     r'tau1 must be a real number'),
    ('lmi-tau1', lambda: design_lmi(ROBOT, tau1=-1), ValueError,
     r'tau1 must be > 0'),
    ('lmi-observer', lambda: design_lmi(ROBOT, observer='magic'),
     ValueError, r"observer must be 'joint' or 'lipschitz'; received 'magic'"),
    ('lmi-model', lambda: design_lmi(None), TypeError,
     r'model must be an NCSModel'),
    ('lmi-gain-bound', lambda: design_lmi(ROBOT, gain_bound=0), ValueError,
     r'gain_bound must be > 0; received 0'),
    ('lmi-hinf-bound', lambda: design_lmi(ROBOT, hinf_bound=-1), ValueError,
     r'hinf_bound must be > 0'),
    # --- strings where numbers are due ----------------------------------------
    ('pole-placement-poles-str', lambda: nc.design_pole_placement(
        ROBOT, observer_poles='abc'), TypeError,
     r"observer_poles must be 6 numbers \(real or complex poles\); received 'abc' "
     r"\(str\)"),
    ('pole-placement-poles-str-list', lambda: nc.design_pole_placement(
        ROBOT, controller_poles=['-1'] * NB), TypeError,
     r'controller_poles must be 5 numbers .*received \[.-1.'),
    ('pi-tracking-poles-str', lambda: design_pi_tracking(ROBOT, poles='abc'),
     TypeError, r"poles must be a list of numbers \(real or complex poles\); "
     r"received 'abc'"),
    ('adaptive-observer-poles-str', lambda: design_adaptive_observer(
        ROBOT, observer_poles='fast'), TypeError,
     r"observer_poles must be a list of numbers .*received 'fast'"),
    ('plant-divergence-bound-str', lambda: nc.create_plant_iosystem(
        ROBOT, divergence_bound='1e6'), TypeError,
     r"divergence_bound must be a real number; received '1e6' \(str\)"),
    ('batch-divergence-bound-str', lambda: simulate_batch(
        ROBOT, gains=GAINS, duration=0.1, divergence_bound='big'), TypeError,
     r"divergence_bound must be a real number; received 'big'"),
    ('fit-delay-str', lambda: network.fit_delay('abc'), TypeError,
     r"samples must be real numbers; received 'abc' \(str\)"),
    ('fit-delay-str-list', lambda: network.fit_delay(['0.1', '0.2']), TypeError,
     r"samples must be real numbers; received \['0\.1', '0\.2'\]"),
    ('tracking-rms-t0-str', lambda: tracking_rms(np.arange(3.0), np.zeros(3),
                                                 np.zeros(3), 'a', 2.0),
     TypeError, r"t0 must be a real number; received 'a'"),
    # --- float indices (never truncated) --------------------------------------
    ('pi-tracking-tracked-float', lambda: design_pi_tracking(ROBOT, tracked=(0.7,)),
     TypeError, rf'tracked must list output indices in \[0, {P}\); received \[0\.7\] '
     r'\(0\.7 is float; expected a non-empty sequence of distinct integers\)'),
    ('pi-tracking-tracked-int', lambda: design_pi_tracking(ROBOT, tracked=0),
     TypeError, r'tracked must list output indices .*received 0 \(int; expected a '
     r'non-empty sequence'),
    ('pi-tracking-tracked-repeated', lambda: design_pi_tracking(ROBOT, tracked=(0, 0)),
     ValueError, r'tracked must list output indices .*received \(0, 0\) \(expected '
     r'a non-empty sequence of distinct integers\)'),
    ('pi-law-tracked-float', lambda: create_pi_ftc_iosystem(
        ROBOT, np.zeros((M, NB)), np.zeros((M, 1)), np.zeros((M, L)),
        tracked=[0.0]), TypeError, r'tracked must list .*received \[0\.0\] '
     r'\(0\.0 is float;'),
    ('tasks-jobs-float', lambda: run_tasks(abs, [(1,)], jobs=1.5), ValueError,
     r'jobs must be a positive integer \(local processes; a float is not truncated\); '
     r'received 1\.5'),
    # --- bounds in the wrong order, negative lengths --------------------------
    ('intermittent-stop-before-start', lambda: faults.Intermittent(
        5.0, 1.0, 0.5, 1.0, stop=2.0), ValueError,
     r'stop must be > start=5\.0; received 2\.0'),
    ('tracking-rms-reversed', lambda: tracking_rms(np.arange(3.0), np.zeros(3),
                                                   np.zeros(3), 2.0, 1.0),
     ValueError, r't1 must be >= t0=2\.0; received 1\.0'),
    ('delay-samples-skip-negative', lambda: effective_delay_samples(
        network.network_spec('exp'), model=ROBOT, duration=2.0, skip=-1.0),
     ValueError, r'skip must be >= 0; received -1\.0'),
    ('delay-samples-skip-too-long', lambda: effective_delay_samples(
        network.network_spec('exp'), model=ROBOT, duration=2.0, skip=5.0),
     ValueError, r'skip must be <= duration=2\.0 \(s\); received 5\.0'),
    # --- library messages: passed on with the argument's name -----------------
    ('pi-tracking-poles-repeated', lambda: design_pi_tracking(
        ROBOT, poles=[-1.0] * (NB + 1)), ValueError,
     r'poles cannot be placed: at least one of the requested pole is repeated '
     r'more than rank\(B\) times; received \[-1'),
    ('pole-placement-controller-poles-repeated', lambda: nc.design_pole_placement(
        ROBOT, controller_poles=[-2.0] * NB), ValueError,
     r'controller_poles cannot be placed: .*repeated'),
    ('lmi-solver-options-unknown', lambda: design_lmi(
        ROBOT, solver_options={'bogus_option': 1}), TypeError,
     r"solver_options: the CLARABEL solver refused them \(.*'bogus_option'.*\); "
     r"received \{'bogus_option': 1\}"),
    ('allocation-solver-options-unknown', lambda: create_allocation_iosystem(
        np.eye(2), solver_options={'bogus': 1}), ValueError,
     r"solver_options: OSQP refused them \(Unrecognized settings \['bogus'\]\)"),
]


def _edited(sys, block, key, value):
    # A loop whose block's default parameter was edited after construction.
    import copy
    out = copy.deepcopy(sys)
    blk = next(b for b in out.syslist if b.name == block)
    blk.params[key] = value
    out.params[key] = value
    return out


@pytest.mark.parametrize('call,exc,words', [c[1:] for c in API_CASES],
                         ids=[c[0] for c in API_CASES])
def test_api_bad_input(call, exc, words):
    with pytest.raises(exc, match=words):
        call()


# --- the command line ---------------------------------------------------------

# ``OUT`` is a fresh folder of the test, ``FILE`` an existing file in it and
# ``NODIR`` a folder that does not exist.
CLI_CASES = [
    ('sim-dt-nan', ['simulate', '--dt', 'nan'], '--dt'),
    ('sim-dt-negative', ['simulate', '--dt', '-1'], '--dt'),
    ('sim-dt-word', ['simulate', '--dt', 'fast'], '--dt'),
    ('sim-dt-not-divisor', ['simulate', '--dt', '0.003', '--duration', '0.3'],
     'argument --dt: expected a sample time that divides the learning period '
     '--tau1=0.01'),
    ('sim-dt-tau1-not-divisor', ['simulate', '--dt', '0.004', '--tau1',
                                 '0.01', '--duration', '0.4'],
     'argument --dt'),
    ('sim-tau1-zero', ['simulate', '--tau1', '0'], '--tau1'),
    ('sim-tau1-nan', ['simulate', '--tau1', 'nan'], '--tau1'),
    ('sim-duration-zero', ['simulate', '--duration', '0'], '--duration'),
    ('sim-duration-nan', ['simulate', '--duration', 'nan'], '--duration'),
    ('sim-duration-not-multiple', ['simulate', '--duration', '1.005'],
     'argument --duration: expected a multiple'),
    ('sim-duration-not-multiple-dt', ['simulate', '--dt', '0.01',
                                      '--duration', '0.125'],
     'argument --duration'),
    ('sim-seed-negative', ['simulate', '--seed', '-1'], '--seed'),
    ('sim-scenario', ['simulate', '--scenario', 'storm'], '--scenario'),
    ('sim-engine', ['simulate', '--engine', 'gpu'], '--engine'),
    ('sim-network', ['simulate', '--network', 'wifi'], '--network'),
    ('sim-json-nodir', ['simulate', '--json', 'NODIR/m.json'], '--json'),
    ('sim-json-folder', ['simulate', '--json', 'OUT'],
     'argument --json: expected a file path; received the folder'),
    ('sim-npz-folder', ['simulate', '--npz', 'OUT'], '--npz'),
    ('sim-npz-nodir', ['simulate', '--json', 'OUT/m.json', '--npz',
                       'NODIR/t.npz'], '--npz'),
    ('sim-gains-missing', ['simulate', '--gains', 'NODIR/g.json'], '--gains'),
    ('sim-gains-folder', ['simulate', '--gains', 'OUT'], '--gains'),
    ('sim-gains-not-json', ['simulate', '--gains', 'FILE'], '--gains'),
    ('sim-batch-dt-not-divisor', ['simulate', '--engine', 'batch', '--dt',
                                  '0.003', '--duration', '0.3'], '--dt'),
    ('sim-unknown-option', ['simulate', '--speed', '3'], '--speed'),
    ('mc-scheduler-words', ['montecarlo', '--scheduler', 'not an address',
                            '--json', 'OUT/m.json'], '--scheduler'),
    ('mc-scheduler-port', ['montecarlo', '--scheduler', 'tcp://127.0.0.1:0',
                           '--json', 'OUT/m.json'], '--scheduler'),
    ('mc-scheduler-big-port', ['montecarlo', '--scheduler',
                               'tcp://127.0.0.1:99999', '--json',
                               'OUT/m.json'], '--scheduler'),
    ('mc-scheduler-scheme', ['montecarlo', '--scheduler', 'http://host:8786',
                             '--json', 'OUT/m.json'], '--scheduler'),
    ('mc-scheduler-no-port', ['montecarlo', '--scheduler', 'tcp://host',
                              '--json', 'OUT/m.json'], '--scheduler'),
    ('mc-out-file', ['montecarlo', '--json', 'OUT/m.json', '--out', 'FILE'],
     'argument --out: expected a folder; received the file'),
    ('mc-out-nodir', ['montecarlo', '--json', 'OUT/m.json', '--out',
                      'NODIR/sub'], '--out'),
    ('mc-json-folder', ['montecarlo', '--json', 'OUT'], '--json'),
    ('mc-json-nodir', ['montecarlo', '--json', 'NODIR/m.json'], '--json'),
    ('mc-runs-zero', ['montecarlo', '--runs', '0', '--json', 'OUT/m.json'],
     '--runs'),
    ('mc-dt-not-divisor', ['montecarlo', '--dt', '0.003', '--duration', '0.3',
                           '--json', 'OUT/m.json'], 'argument --dt'),
    ('mc-dt-nan', ['montecarlo', '--dt', 'nan', '--json', 'OUT/m.json'],
     '--dt'),
    ('mc-mean-delay', ['montecarlo', '--mean-delay', '-1', '--json',
                       'OUT/m.json'], '--mean-delay'),
    ('mc-tau1-gains-mismatch', ['montecarlo', '--tau1', '0.02', '--gains',
                                'DESIGN', '--json', 'OUT/m.json'],
     'argument --tau1: the design in --gains has tau1=0.01'),
    ('dg-nofault', ['diagnose', '--scenario', 'nofault', '--json',
                    'OUT/d.json'], '--scenario'),
    ('dg-hold-negative', ['diagnose', '--hold', '-1', '--json', 'OUT/d.json'],
     '--hold'),
    ('dg-hold-nan', ['diagnose', '--hold', 'nan', '--json', 'OUT/d.json'],
     '--hold'),
    ('dg-dt-not-divisor', ['diagnose', '--dt', '0.003', '--duration', '30',
                           '--json', 'OUT/d.json'], 'argument --dt'),
    ('dg-json-folder', ['diagnose', '--json', 'OUT'], '--json'),
    ('dg-out-file', ['diagnose', '--json', 'OUT/d.json', '--out', 'FILE'],
     '--out'),
    ('dg-duration-window', ['diagnose', '--duration', '5', '--json',
                            'OUT/d.json'], '--duration'),
    ('dg-scheduler', ['diagnose', '--scheduler', 'localhost', '--json',
                      'OUT/d.json'], '--scheduler'),
    ('design-json-folder', ['design', '--json', 'OUT'], '--json'),
    ('design-network-mean', ['design', '--network', 'mean', '--json',
                             'OUT/x.json'], '--network'),
    ('design-protocol', ['design', '--network', 'exp', '--protocol', 'last',
                         '--json', 'OUT/x.json'], '--protocol'),
    ('design-rho-max', ['design', '--rho-max', '0'], '--rho-max'),
    ('analyze-network-mean', ['analyze', '--network', 'mean', '--json',
                              'OUT/a.json'], '--network'),
    ('analyze-json-nodir', ['analyze', '--network', 'exp', '--json',
                            'NODIR/a.json'], '--json'),
    ('analyze-missing-json', ['analyze', '--network', 'exp'], '--json'),
    ('reproduce-out-file', ['reproduce', '--out', 'FILE'], '--out'),
    ('reproduce-json-nodir', ['reproduce', '--out', 'OUT/r', '--json',
                              'NODIR/r.json'], '--json'),
    ('reproduce-json-folder', ['reproduce', '--out', 'OUT/r', '--json',
                               'OUT'], '--json'),
    ('reproduce-jobs', ['reproduce', '--out', 'OUT/r', '--jobs', '0'],
     '--jobs'),
    ('reproduce-duration', ['reproduce', '--out', 'OUT/r', '--duration',
                            '-1'], '--duration'),
    ('no-command', [], 'command'),
]


@pytest.fixture(scope='module')
def design_json(tmp_path_factory):
    """A design JSON of the robot (pole placement, tau1 = 0.01)."""
    from ncsftc_control.analysis.netdesign import design_to_dict
    path = tmp_path_factory.mktemp('design') / 'gains.json'
    path.write_text(json.dumps(design_to_dict(GAINS, ROBOT.lam)))
    return path


def _run_cli(argv):
    try:
        return main(argv)
    except SystemExit as exc:       # argparse's own usage errors
        return exc.code


@pytest.mark.parametrize('argv,words', [c[1:] for c in CLI_CASES],
                         ids=[c[0] for c in CLI_CASES])
def test_cli_bad_input(tmp_path, capsys, design_json, argv, words):
    out = tmp_path / 'out'
    out.mkdir()
    existing = out / 'existing.txt'
    existing.write_text('keep me\n')
    subst = {'OUT': str(out), 'FILE': str(existing),
             'NODIR': str(tmp_path / 'missing'), 'DESIGN': str(design_json)}
    argv = [subst.get(a.split('/')[0], a.split('/')[0])
            + a[len(a.split('/')[0]):] for a in argv]
    code = _run_cli(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert words in err[0] and 'Traceback' not in err[0]
    # nothing written, nothing truncated, no temporary files left
    assert sorted(os.listdir(out)) == ['existing.txt']
    assert existing.read_text() == 'keep me\n'
    assert not (tmp_path / 'missing').exists()


# --- outputs are written together or not at all ------------------------------

def test_serialisation_error_never_truncates(tmp_path):
    path = tmp_path / 'm.json'
    path.write_text('{"old": 1}\n')
    with pytest.raises(TypeError, match='not JSON serialisable: object'):
        _write_json(str(path), {'x': object()})
    assert path.read_text() == '{"old": 1}\n'
    assert os.listdir(tmp_path) == ['m.json']


def test_failed_command_leaves_no_partial_outputs(tmp_path):
    folder = tmp_path / 'figures'          # an --out folder to be created
    js = tmp_path / 'r.json'
    js.write_text('old\n')
    with pytest.raises(RuntimeError, match='the plot failed'):
        with _Outputs() as out:
            out.json(str(js), {'a': 1})
            out.npz(str(folder / 'b.npz'), t=np.arange(3))
            raise RuntimeError('the plot failed')
    assert js.read_text() == 'old\n'
    assert sorted(os.listdir(tmp_path)) == ['r.json']


def test_outputs_committed_together(tmp_path):
    folder = tmp_path / 'figures'
    with _Outputs() as out:
        out.json(str(tmp_path / 'r.json'), {'a': np.float64(1.5)})
        out.npz(str(folder / 'b.dat'), t=np.arange(3))
        assert not (tmp_path / 'r.json').exists()      # not before the end
    assert json.loads((tmp_path / 'r.json').read_text()) == {'a': 1.5}
    np.testing.assert_array_equal(np.load(folder / 'b.dat')['t'], [0, 1, 2])
    assert sorted(os.listdir(tmp_path)) == ['figures', 'r.json']


def test_cli_dt_with_tau1_runs(tmp_path):
    # --dt 0.003 is refused with the default tau1 but runs with --tau1 0.009
    js = tmp_path / 'm.json'
    code = main(['simulate', '--dt', '0.003', '--tau1', '0.009',
                 '--duration', '0.9', '--json', str(js)])
    assert code == 0
    rep = json.loads(js.read_text())
    assert rep['dt'] == 0.003 and rep['tau1'] == 0.009


def test_unknown_params_pass_through_a_user_block():
    # a user's own block may read any key: the key is then not refused
    import control as ct
    user = ct.nlsys(None, lambda t, x, u, params: u * params.get('k', 1.0),
                    inputs=['u[0]'], outputs=['v[0]'], name='user')
    sys = ct.interconnect([cl().syslist[2], user], inputs=['z[0]', 'f[0]', 'u[0]'],
                          outputs=['y[0]', 'v[0]'])
    resp = nc.simulate(sys, [0, 0.5, 1], U=np.ones((3, 3)), params={'k': 2.0})
    np.testing.assert_allclose(resp.outputs[1], 2.0)
    with pytest.raises(ValueError, match=r"params\['plant_divergence_bound'\]"):
        nc.simulate(sys, [0, 1], params={'plant_divergence_bound': -1})


def test_reproduce_writes_all_or_nothing(tmp_path, monkeypatch):
    import ncsftc_control.studies.reproduce as rep
    argv = ['reproduce', '--duration', '1', '--scenarios', 'case1',
            '--configs', 'ftc', '--jobs', '1', '--no-progress']
    out, js = tmp_path / 'rep', tmp_path / 'r.json'
    draw = rep.draw_figures

    def broken(*args, **kwargs):
        draw(*args, **kwargs)               # the figures are made, then
        raise RuntimeError('disk full')     # the run fails before the tables
    monkeypatch.setattr(rep, 'draw_figures', broken)
    with pytest.raises(RuntimeError, match='disk full'):
        main(argv + ['--out', str(out), '--json', str(js)])
    assert os.listdir(tmp_path) == []       # no figures, no JSON, no folder
    monkeypatch.setattr(rep, 'draw_figures', draw)
    assert main(argv + ['--out', str(out), '--json', str(js)]) == 0
    assert json.loads(js.read_text())['runs'][0]['scenario'] == 'case1'
    names = sorted(os.listdir(out))
    assert 'results.md' in names and any(n.endswith('.png') for n in names)
    assert not any(n.startswith('.ncsftc-') for n in names)
