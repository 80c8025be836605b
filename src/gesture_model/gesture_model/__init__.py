"""Gesture data and models (Levine 2009, chapters 2, 3, 5 and 6).

BVH+WAV corpora, gesture-phase segmentation, the five motion parameters, the HMM/CRF models, online
inference, and the node that predicts motion-parameter horizons.
"""
