"""tamp_ocp's web viewer (viser): ``python -m viz PATH`` plays a TAMP run written by ``run.py mode=plan``.

It consumes saved files only; nothing in ``tamp_ocp/`` imports it (tests/test_layers.py). Modules:
:mod:`viz.recording` reads and checks a run, :mod:`viz.scenes` draws each domain from the project's models,
:mod:`viz.app` is the server and its GUI."""

from viz.app import Viewer, ViewerError
from viz.recording import Recording, RecordingError, load_recording

__all__ = ["Viewer", "ViewerError", "Recording", "RecordingError", "load_recording"]
