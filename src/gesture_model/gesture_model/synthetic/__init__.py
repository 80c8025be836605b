"""SYNTHETIC co-speech corpus: espeak-ng speech and character BVH motion from one hidden discourse state.

Output of this package is SYNTHETIC wherever it is used: its ``manifest.yaml`` carries ``synthetic: true``,
the corpus cache built from it (:mod:`gesture_model.corpus`) inherits the flag, and the generated directory
has a README saying so. The model is documented in ``docs/synthetic_corpus.md``; the entry point is
:func:`gesture_model.synthetic.generator.generate_corpus` (``gesture-corpus synth``).

Modules: :mod:`.discourse` (hidden state chain and per-state speech/gesture styles), :mod:`.speech`
(espeak-ng), :mod:`.gestures` (beats, gesture units, trajectories), :mod:`.generator` (files and corpus),
:mod:`.text_bank` (the sentences).
"""
