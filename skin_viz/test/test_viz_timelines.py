"""Tier 1: the Rerun view logs on the time the data carry, by Rerun's own reader."""

from __future__ import annotations

import pytest

from skin_viz.rerun_view import RerunView, SIM_TIMELINE, TIMELINE
from skin_viz.scene import Scene

#: The timelines the SDK adds to every row by itself (its own wall clock and call count).
BUILT_IN = {'log_time', 'log_tick'}


def _timelines(path):
    """Each of our timelines in the recording's temporal chunks: its Arrow type and values (ns)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    found = {}
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        for name in set(chunk.timeline_names) - BUILT_IN:
            column = batch.column(name)
            found[name] = (str(column.type), column.cast(pa.int64()).to_pylist())
    return found


@pytest.mark.parametrize('sim_time', [False, True])
def test_the_view_logs_wall_clock_as_dates_and_sim_time_as_durations(tmp_path, sim_time):
    import rerun as rr

    path = tmp_path / 'view.rrd'
    recording = rr.RecordingStream('timelines')
    recording.save(str(path))
    view = RerunView(recording, Scene('skin', [('seg0', 0.0175, 0.1)], 8, 0.5), sim_time)
    seconds = 12.5 if sim_time else 1.8e9  # a plant 12.5 s in, or a wall clock in 2027
    view.at(seconds)
    view.curvature('seg0', 'estimated', 1.0, -0.5)
    recording.flush()
    recording.disconnect()
    timelines = _timelines(path)
    name = SIM_TIMELINE if sim_time else TIMELINE
    assert set(timelines) == {name}
    kind, values = timelines[name]
    assert kind == ('duration[ns]' if sim_time else 'timestamp[ns]'), kind
    assert values[0] == pytest.approx(seconds * 1e9, rel=1e-12)
