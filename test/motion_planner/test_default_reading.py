"""The planner's default library and the default model describe motion with the same section-3.3 reading.

Horizons carry parameter values only; if the library's segments used the other reading (printed: norm
of the mean vector; magnitude: mean of norms) the parameter cost of section 7.2 would compare numbers
in different units and selection would silently degrade.
"""

from gesture_model.corpus import DEFAULT_READING
from gesture_model.train_cli import _parser as train_parser
from motion_planner.default_library import LIBRARY_READING


def test_default_library_reading_is_the_models_reading() -> None:
    assert LIBRARY_READING == DEFAULT_READING
    assert train_parser().parse_args(["corpus", "-o", "m.npz"]).reading == DEFAULT_READING
