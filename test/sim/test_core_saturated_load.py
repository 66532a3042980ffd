"""The saturated law of Section 2.5 and the attitude-delay analysis (Theorem 2.5.3)."""
import itertools
import math
import subprocess
import sys

import numpy as np
import pytest

from tps_control import trajectories
from tps_control.delay_analysis import (A_bar_h, A_h, char_poly, is_exponentially_stable, max_real_part,
                                        min_k_theta_bar, necessary_bound, routh_first_column)
from tps_control.saturated_load import SaturatedGains, SaturatedLoadController, sat
from tps_control.slung_load import SlungLoadParams
from tps_sim_bridge.figures.load_experiments import PARAMS, experiment
from tps_sim_bridge.plant.slung_load import Push, SlungLoadPlant, SlungLoadState

GAINS = SaturatedGains()  # the experiments of 2.5.7


def test_saturation_function_and_its_bound():
    x = np.linspace(-50, 50, 1001)
    assert np.all(np.abs(sat(x, 0.5)) < 0.5)
    assert math.isclose((sat(1e-6, 0.5) - sat(-1e-6, 0.5)) / 2e-6, 1.0, rel_tol=1e-9)  # slope 1 at 0


def test_law_at_hover_is_the_total_weight():
    ctrl = SaturatedLoadController(PARAMS, trajectories.Hover((0, 0, 0.5)))
    p = np.array((0, 0, 0.5))
    cmd = ctrl.update(0.0, p + PARAMS.L * np.array((0, 0, 1.0)), np.zeros(3), p, np.zeros(3))
    assert np.allclose(cmd.force_world, (0, 0, (PARAMS.M + PARAMS.m) * PARAMS.gravity))
    assert math.isclose(cmd.tension, PARAMS.m * PARAMS.gravity, rel_tol=1e-12)


def test_matrices_have_the_characteristic_polynomials():
    for kp, kv, kth, kb in itertools.product((1.0, 3.5), (2.0, 5.5), (-2.0, 0.0, 1.5), (0.5, 1 / 0.6, 5.0)):
        assert np.allclose(np.poly(A_h(PARAMS, kp, kv, kth)), char_poly(PARAMS, kp, kv, kth), rtol=1e-10)
        assert np.allclose(np.poly(A_bar_h(PARAMS, kp, kv, kth, kb)), char_poly(PARAMS, kp, kv, kth, kb), rtol=1e-10)


def test_routh_matches_eigenvalues_over_a_grid():
    """The analytic Routh condition against numeric eigenvalues of (2.5.32)."""
    agree = 0
    for kp, kv, kth, kb in itertools.product(np.linspace(0.5, 6, 6), np.linspace(0.5, 8, 6),
                                             np.linspace(-6, 4, 6), np.geomspace(0.1, 20, 9)):
        routh = bool(np.all(routh_first_column(char_poly(PARAMS, kp, kv, kth, kb)) > 0))
        re = max_real_part(A_bar_h(PARAMS, kp, kv, kth, kb))
        if abs(re) > 1e-6:
            assert routh == (re < 0), (kp, kv, kth, kb, re)
            agree += 1
    assert agree > 1500


def test_theorem_2_5_3_bound_for_k_theta_zero():
    """k_theta = 0: stable iff k_theta_bar > max_h k_p,h / k_v,h."""
    g = SaturatedGains(k_theta=0.0)
    assert math.isclose(min_k_theta_bar(PARAMS, g), 3.5 / 5.5, rel_tol=1e-8)
    assert is_exponentially_stable(PARAMS, g, 3.5 / 5.5 * 1.01)
    assert not is_exponentially_stable(PARAMS, g, 3.5 / 5.5 * 0.99)


def test_bound_with_the_experiment_gains():
    """k_theta = -2: (2.5.37) is necessary (1.0 s^-1) but not sufficient; Routh gives 1.98 s^-1."""
    kb = min_k_theta_bar(PARAMS, GAINS)
    print(f"experiment gains: necessary bound {necessary_bound(GAINS):.3f} 1/s, Routh bound {kb:.4f} 1/s")
    assert necessary_bound(GAINS) == pytest.approx(1.0)
    assert 1.9 < kb < 2.1
    assert max_real_part(A_bar_h(PARAMS, 3.5, 5.5, -2.0, kb * 1.001)) < 0 < max_real_part(
        A_bar_h(PARAMS, 3.5, 5.5, -2.0, kb * 0.999))
    assert is_exponentially_stable(PARAMS, GAINS, None)  # without delay: stable
    with pytest.raises(ValueError, match="unstable"):
        min_k_theta_bar(PARAMS, SaturatedGains(k_theta=20.0))


def hover_after_push(k_theta_bar, duration=30.0):
    ctrl = SaturatedLoadController(PARAMS, trajectories.Hover((0, 0, 0.5)))
    plant = SlungLoadPlant(PARAMS, SlungLoadState.hanging((0, 0, 0.5), PARAMS.L), k_theta_bar=k_theta_bar,
                           pushes=[Push(0.5, "load", (0.01, 0.0, 0.0))])
    theta = []
    while plant.t < duration:
        try:
            cmd = ctrl.update(plant.t, plant.state.P, plant.state.V, plant.state.p, plant.state.v)
        except ValueError:  # the cable went slack: diverged
            break
        plant.advance(0.005, cmd.force_world)
        theta.append(plant.cable_angles()[1])
    return np.abs(np.array(theta))


def test_theorem_2_5_3_in_simulation():
    """Above the computed bound the pushed load settles; below it the swing grows at the rate
    of the rightmost eigenvalue of (2.5.32) until the cable goes slack."""
    kb = min_k_theta_bar(PARAMS, GAINS)
    stable = hover_after_push(1.3 * kb)
    assert stable[-400:].max() < 0.05 * stable.max()
    unstable = hover_after_push(0.7 * kb)
    peaks = [unstable[i:i + 1000].max() for i in range(1000, 5000, 1000)]  # 5 s windows from 5 s
    rate = np.log(peaks[-1] / peaks[0]) / 15.0
    predicted = max_real_part(A_bar_h(PARAMS, 3.5, 5.5, -2.0, 0.7 * kb))
    print(f"k_theta_bar = 0.7 x bound: swing grows at {rate:.4f} 1/s, eigenvalue predicts {predicted:.4f} 1/s")
    assert predicted > 0 and abs(rate - predicted) < 0.2 * predicted


@pytest.mark.parametrize("name, thesis_deg", [("square", 3.2), ("circle", 5.0)])
def test_experiments_cable_angle_spread(name, thesis_deg):
    """2.5.7's square and circle: the larger std of the cable angles, against the thesis's flights
    (3.2 deg and 5 deg measured; 1.6 deg for perfect tracking of the circle)."""
    log = experiment(name)
    std = log.cable_angle_std_deg(10.0, log.t[-1])
    print(f"{name}: cable-angle std {std:.2f} deg (thesis flight: {thesis_deg} deg)")
    assert np.all(log.taut)
    assert std < thesis_deg  # a noise-free simulation swings less than the real flight
    if name == "circle":
        assert std >= 1.55  # perfect tracking already needs 1.6 deg
        assert abs(std - 1.6) < 0.5


def test_hover_pushes_are_damped():
    log = experiment("hover")
    ang = np.degrees(np.abs(log.cable_angles)).max(axis=1)
    for t_push in (8.0, 18.0, 28.0):
        peak = ang[log.window(t_push, t_push + 2.0)].max()
        later = ang[log.window(t_push + 6.0, t_push + 8.0)].max()
        assert peak > 1.0 and later < 0.15 * peak, (t_push, peak, later)


def test_root_loci_script_writes_the_figures(tmp_path):
    out = subprocess.run([sys.executable, "-m", "tps_sim_bridge.figures.root_loci", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for name in ("fig_2_13_root_locus_k_theta.png", "fig_2_14a_delay_k_theta.png", "fig_2_14b_delay_k_theta_bar.png"):
        assert (tmp_path / name).stat().st_size > 10_000


@pytest.mark.parametrize("kwargs, name", [(dict(k_p=(1.0, -1.0, 1.0)), "k_p"), (dict(sigma_i_z=0.0), "sigma_i_z"),
                                          (dict(k_theta=float("nan")), "k_theta"), (dict(k_i_z=-1.0), "k_i_z")])
def test_bad_gains_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SaturatedGains(**kwargs)


def test_integral_action_removes_a_thrust_disturbance():
    """Remark 2.5.4: a constant thrust disturbance leaves a z offset without the integral."""
    def z_offset(k_i):
        g = SaturatedGains(k_i_z=k_i)
        ctrl = SaturatedLoadController(PARAMS, trajectories.Hover((0, 0, 0.5)), g)
        plant = SlungLoadPlant(PARAMS, SlungLoadState.hanging((0, 0, 0.5), PARAMS.L), disturbance=-0.5,
                               k_theta_bar=5.0)
        for _ in range(int(60 / 0.005)):
            cmd = ctrl.update(plant.t, plant.state.P, plant.state.V, plant.state.p, plant.state.v)
            plant.advance(0.005, cmd.force_world)
        return plant.state.p[2] - 0.5

    assert abs(z_offset(0.0)) > 0.02
    assert abs(z_offset(0.25)) < 0.005
