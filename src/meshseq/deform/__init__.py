"""Keyframe deformer (paper §2): ALS with subspace initialization, linear baselines, handles."""

from .deformer import DeformResult, Deformer, deform
from .handles import Anchor, HandleDeformer, Rigid, deform_handles
from .system import ArapSystem

__all__ = ["Deformer", "DeformResult", "deform", "ArapSystem", "HandleDeformer", "Rigid", "Anchor", "deform_handles"]
