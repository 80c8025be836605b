"""The project's default model: a continuous remapped HMM trained on the synthetic corpus.

The pipeline needs a model on a fresh machine, without any recorded data. The default is fully
determined by code and seeds:

1. ``gesture-corpus synth DIR --seed 0 --train-minutes 12 --test-minutes 7 --build`` (the SYNTHETIC
   corpus of :mod:`gesture_model.synthetic`, built into ``DIR/corpus_cache``);
2. ``gesture-train DIR/corpus_cache -o default.npz --model remapped --states 48 --context 3 --seed 0``
   (section 5.2's remapped HMM at the report's size, c_x = 3 as in Table 6.2).

Where it is looked for (:func:`find_default_model`), first hit wins:

* ``$GESTURE_MODEL_CACHE/default.npz`` when that variable is set (an explicit choice);
* ``gesture_model/data/models/default.npz`` inside the installed package (if it is committed);
* ``$GESTURE_ROOT/.cache/models/default.npz`` (``.cache/`` is gitignored; ``scripts/env.sh`` sets
  GESTURE_ROOT), else ``~/.cache/gesture/models/default.npz``.

A build writes to the first of these cache directories (never into the package).

Build it with ``python -m gesture_model.default_model`` (prints the path; ``--force`` rebuilds).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from gesture_model import corpus_cli
from gesture_model.corpus import MANIFEST_NAME, CorpusError
from gesture_model.model_io import save_model
from gesture_model.train_cli import corpus_hash, resolve_corpus, train

DEFAULT_MODEL_FILE = "default.npz"
SYNTH_ARGS = ("--seed", "0", "--train-minutes", "12", "--test-minutes", "7")
MODEL_CHOICE, STATES, CONTEXT, SEED = "remapped", 48, 3, 0


class DefaultModelMissing(FileNotFoundError):
    """No default model has been built on this machine."""


def packaged_model_path() -> Path:
    return Path(str(resources.files("gesture_model").joinpath("data", "models", DEFAULT_MODEL_FILE)))


def cache_dir() -> Path:
    """Where a built default model lives (see the module docstring)."""
    if os.environ.get("GESTURE_MODEL_CACHE"):
        return Path(os.environ["GESTURE_MODEL_CACHE"])
    if os.environ.get("GESTURE_ROOT"):
        return Path(os.environ["GESTURE_ROOT"]) / ".cache" / "models"
    return Path.home() / ".cache" / "gesture" / "models"


def find_default_model() -> Path | None:
    built = cache_dir() / DEFAULT_MODEL_FILE
    candidates = [built] if os.environ.get("GESTURE_MODEL_CACHE") else [packaged_model_path(), built]
    for path in candidates:
        if path.is_file():
            return path
    return None


def default_model_path() -> Path:
    """The default model's path; :class:`DefaultModelMissing` (saying how to build it) if there is none."""
    path = find_default_model()
    if path is None:
        raise DefaultModelMissing(
            f"no default model at {cache_dir() / DEFAULT_MODEL_FILE} (nor in the package); build it with "
            "'python -m gesture_model.default_model' (about 30 s) or pass a model file")
    return path


def build_default_model(output: Path | None = None, corpus_dir: Path | None = None) -> Path:
    """Generate the synthetic corpus (reused if already built) and train the default model on it."""
    output = output or cache_dir() / DEFAULT_MODEL_FILE
    corpus_dir = corpus_dir or output.parent / "synthetic_corpus_seed0"
    if not (corpus_dir / MANIFEST_NAME).is_file():
        status = corpus_cli.main(["synth", str(corpus_dir), *SYNTH_ARGS])
        if status != 0:
            raise CorpusError(f"gesture-corpus synth {corpus_dir} failed with status {status}")
    # builds DIR/corpus_cache, or brings a cache of an older format or code up to date (reusing what is valid)
    corpus = resolve_corpus(corpus_dir)
    model, settings = train(corpus, MODEL_CHOICE, STATES, CONTEXT, SEED)
    settings["generated_by"] = "python -m gesture_model.default_model"
    return save_model(model, output, corpus_hash=corpus_hash(corpus), settings=settings)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gesture_model.default_model", description=__doc__.split("\n")[0])
    parser.add_argument("--force", action="store_true", help="rebuild even if a default model exists")
    parser.add_argument("-o", "--output", type=Path, default=None, help=f"default: {cache_dir() / DEFAULT_MODEL_FILE}")
    args = parser.parse_args(argv)
    existing = find_default_model()
    if existing is not None and not args.force and args.output is None:
        print(existing)
        return 0
    start = time.perf_counter()
    try:
        path = build_default_model(args.output)
    except (CorpusError, ValueError, OSError) as error:
        print(f"default_model: {error}", file=sys.stderr)
        return 2
    print(f"default_model: built in {time.perf_counter() - start:.1f} s ({path.stat().st_size / 1024:.0f} KiB)",
          file=sys.stderr)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
