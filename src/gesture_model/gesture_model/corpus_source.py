"""What a corpus directory holds, as found on disk or listed in its manifest (Levine 2009, section 2.1).

The types the corpus layouts (:mod:`gesture_model.corpus_layouts`) produce and the corpus build
(:mod:`gesture_model.corpus`) consumes, in a module of their own so neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

Split = Literal["train", "val", "test"]


class CorpusError(ValueError):
    """A corpus problem; the message names the file and the problem."""


class MissingPartnerError(CorpusError):
    """A WAV without its BVH or a BVH without its WAV."""


@dataclass(frozen=True)
class PairSpec:
    """One WAV+BVH pair as found on disk or listed in the manifest."""

    name: str
    wav: Path
    bvh: Path
    skeleton: str | None = None
    audio_offset_s: float = 0.0
    split: Split | None = None
    #: the person speaking and moving, when the layout or manifest names them (per-speaker normalisation)
    speaker: str | None = None
    #: the role in a two-party recording (GENEA 2023: main-agent or interloctr), informative
    role: str | None = None


@dataclass(frozen=True)
class CorpusSource:
    """The pairs of a corpus directory and its manifest-level settings."""

    root: Path
    pairs: tuple[PairSpec, ...]
    synthetic: bool = False
    description: str = ""
    skeleton: str | None = None
    duration_tolerance_s: float | None = None
    manifest: Path | None = None
    #: how the pairs were found: "manifest" or a layout of gesture_model.corpus_layouts
    layout: str = "manifest"
    #: files left out, each with the reason (e.g. GENEA test WAVs whose motion is withheld)
    skipped: tuple[str, ...] = ()
