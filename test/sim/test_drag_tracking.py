"""The issue's table, in process (bench/bench_drag_tracking.py, 20 s flights here): rotor drag
on IRIS and a 30 g vehicle, circle 1 m at 0.2 rev/s. Goals: compensated <= 1/5 of
uncompensated, and below the SE(3) baseline at the same linear gains."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import bench_drag_tracking as bench  # noqa: E402


@pytest.fixture(scope="module", params=bench.VEHICLES, ids=lambda v: v.name.split()[0])
def row(request):
    veh = request.param
    return veh, {label: bench.rms_mm(label, veh, 20.0)
                 for label in ("TPS uncompensated", "TPS compensated", "SE(3)")}


def test_compensation_cuts_the_drag_error_fivefold_and_beats_se3(row):
    veh, rms = row
    print(f"{veh.name}: " + ", ".join(f"{k} {v:.1f} mm" for k, v in rms.items()))
    assert rms["TPS compensated"] <= rms["TPS uncompensated"] / 5.0
    assert rms["TPS compensated"] < rms["SE(3)"]
    # and the drag is real: without compensation it costs more than 2 cm on either vehicle
    assert rms["TPS uncompensated"] > 20.0
