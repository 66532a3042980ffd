"""Simulated mocap core: its rate, latency, jitter, noise, dropout and occlusion statistics
measured from its output against the configuration (many frames, fixed seed)."""
import numpy as np
import pytest

from tps_control.geometry import quat_to_rot
from tps_sim_bridge.autopilot.inner_loops import log_so3
from tps_sim_bridge.sil.simulated_mocap import MocapConfig, Occlusion, SimulatedMocap, parse_occlusion


def run(cfg, seconds=20.0, dt=1 / 1200):
    R0 = np.eye(3)
    m = SimulatedMocap(cfg, ["a", "b"])
    out, t, n = [], 0.0, 0
    while t < seconds:
        n += 1
        t = n * dt
        if t >= m.next_capture_time() - 0.5 * dt:
            m.capture(t, {"a": (np.array((1.0, 2.0, 3.0)), R0), "b": (np.zeros(3), R0)})
        out += [(t, s) for s in m.due(t)]
    return m, out


def test_statistics_match_configuration():
    cfg = MocapConfig(rate_hz=200, latency_s=0.02, jitter_s=0.002, position_noise_m=0.001,
                      attitude_noise_rad=0.003, dropout_prob=0.1, seed=7)
    m, out = run(cfg)
    a = [(t, s) for t, s in out if s.body == "a"]
    stamps = np.array([s.stamp for _, s in a])
    frames = np.round(stamps * 200).astype(int)
    assert np.allclose(stamps * 200, frames, atol=0.25)            # on the 200 Hz grid
    assert abs(len(a) / 4000 - 0.9) < 0.02                         # 10 % dropouts of 4000 frames
    lat = np.array([t - s.stamp for t, s in a])
    assert abs(lat.mean() - 0.02) < 0.001 and abs(lat.std() - 0.002) < 0.0006
    pos = np.array([s.p for _, s in a]) - (1.0, 2.0, 3.0)
    assert np.allclose(pos.std(axis=0), 0.001, rtol=0.08) and np.all(np.abs(pos.mean(axis=0)) < 1e-4)
    ang = np.array([log_so3(quat_to_rot(s.q)) for _, s in a])
    assert np.allclose(ang.std(axis=0), 0.003, rtol=0.08)
    assert [s.stamp for _, s in a] == sorted(s.stamp for _, s in a)   # per-body order kept


def test_deterministic_given_seed():
    cfg = MocapConfig(latency_s=0.01, jitter_s=0.001, position_noise_m=0.01, dropout_prob=0.2, seed=3)
    _, o1 = run(cfg, 2.0)
    _, o2 = run(cfg, 2.0)
    assert [(t, s.body, tuple(s.p)) for t, s in o1] == [(t, s.body, tuple(s.p)) for t, s in o2]


def test_occlusion_windows():
    cfg = MocapConfig(occlusions=(Occlusion("a", 1.0, 1.5), parse_occlusion("* 3 3.25")), seed=1)
    m, out = run(cfg, 5.0)
    a = np.array([s.stamp for _, s in out if s.body == "a"])
    b = np.array([s.stamp for _, s in out if s.body == "b"])
    assert not np.any((a >= 1.0) & (a < 1.5)) and np.any((b >= 1.0) & (b < 1.5))
    assert not np.any((a >= 3.0) & (a < 3.25)) and not np.any((b >= 3.0) & (b < 3.25))
    assert m.occluded == 100 + 2 * 50


@pytest.mark.parametrize("bad", [dict(rate_hz=0.0), dict(dropout_prob=1.5), dict(latency_s=float("nan"))])
def test_bad_configuration_names_field(bad):
    with pytest.raises(ValueError, match=list(bad)[0]):
        MocapConfig(**bad)
    with pytest.raises(ValueError, match="t_start"):
        parse_occlusion("a x 2")
