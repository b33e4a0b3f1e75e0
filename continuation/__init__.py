"""Problem-agnostic numerical continuation of R(u, p) = 0 in one parameter.

Knows vectors, sparse matrices and a scalar parameter, nothing about the model behind
them (imports only numpy and scipy). In the spirit of BifurcationKit.jl:

    problem  - any object with residual/jacobian/dparam (continuation.problem documents
               the optional second_derivative, factorize, inner_weights, observables);
               FunctionProblem wraps plain callables
    ContinuationParameters - validated settings (steps, tolerances, bounds, storage)
    continuation(problem, u0, p0, params, events, resume, callback) -> Branch
               natural or pseudo-arclength (Keller) continuation; the default chord
               corrector factors only J (one factorisation per step, at the predicted
               point; the border by Govaerts' mixed block elimination, continuation.
               bordering), small problems use full Newton on the bordered matrix;
               step halving on failure or on a tangent turning too far (branch-jump guard)
    Event, FoldEvent - test functions g(u, p, tangent); zeros located on the branch
    refine_fold - Newton on the minimally augmented fold system (one factorisation a step)
    Branch, SpecialPoint - the results as data, saved after every point, resumable

Example:
    branch = continuation(problem, u0, 0.1, ContinuationParameters(ds=0.05, p_max=4.0))
    [(sp.param, sp.data["null_vector"]) for sp in branch.folds]
"""
from .branch import Branch, SpecialPoint
from .codim2 import fold_curve, fold_curve_events, hopf_curve, hopf_curve_events
from .doublehopf import DoubleHopfSystem, curve_crossings, double_hopf_point, double_hopf_points
from .engine import ContinuationError, continuation
from .events import Event, FoldEvent
from .fold import FoldRefinement, refine_fold
from .foldcurve import FoldCurveProblem
from .hopfcurve import HopfCurveProblem
from .parameters import ContinuationParameters
from .problem import ContinuationProblem, FunctionProblem, SuperLUFactorization, Tangent
from .twoparam import TwoParameterProblem

__all__ = ["Branch", "SpecialPoint", "ContinuationParameters", "continuation",
           "ContinuationError", "Event", "FoldEvent", "refine_fold", "FoldRefinement",
           "ContinuationProblem", "FunctionProblem", "SuperLUFactorization", "Tangent",
           "fold_curve", "hopf_curve", "fold_curve_events", "hopf_curve_events",
           "FoldCurveProblem", "HopfCurveProblem", "TwoParameterProblem",
           "DoubleHopfSystem", "curve_crossings", "double_hopf_point", "double_hopf_points"]
