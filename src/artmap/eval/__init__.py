"""Evaluation of artifact maps against ground truth (the paper's Section IV protocol)."""

from artmap.eval.errors import EvaluationError
from artmap.eval.groundtruth import GroundTruth, GroundTruthObject, load_ground_truth
from artmap.eval.metrics import Outcome, RunEvaluation, aggregate, evaluate

__all__ = [
    "EvaluationError",
    "GroundTruth",
    "GroundTruthObject",
    "Outcome",
    "RunEvaluation",
    "aggregate",
    "evaluate",
    "load_ground_truth",
]
