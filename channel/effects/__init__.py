"""The terms of docs/MODEL.md's equations, one module each ("effects").

A model (channel/model.py) is a list of effects on one layout (channel/layout.py).  Each
effect adds to the residual R(U, Udot; par), to the Jacobian dR/dU, to the mass matrix
B = dR/dUdot and to the parameter derivatives dR/dp of the parameters it uses, and
nothing else: a term left out of the list is never assembled.  An effect returns None (or
adds no block) when it contributes nothing, e.g. fluid inertia without Udot, wall damping
at c_d = 0; the model counts only real contributions (Effect.counts), which is how the
tests show that a steady solve never assembles mass terms.

Interface (ev: an Evaluation of the model at (U, Udot, par), channel/model.py):
    residual(ev)          -> vector (n,) or None (FluidEffect: from element arrays)
    jacobian(ev, blocks)  -> adds element arrays to blocks {pattern block: local array};
                             may return a data array on the pattern (constant parts)
    mass(ev, blocks)      -> the same for B
    dparam(ev, name)      -> dR/d(name) (n,) or None for parameters it does not use
    add_blocks(layout)    -> extra pattern blocks (at build time, before finalize)
"""
from __future__ import annotations


class Blocks(dict):
    """Element arrays by pattern block, summed over the effects that share a block; counts
    the additions (how the model knows whether an effect contributed)."""
    additions = 0


def add(blocks, name, local):
    """Accumulate an element array into blocks[name]."""
    blocks[name] = local if name not in blocks else blocks[name] + local
    blocks.additions += 1


class Effect:
    name = "effect"
    parameters = ()                 # the parameters whose dR/dp it supplies

    def __init__(self):
        self.counts = {"residual": 0, "jacobian": 0, "mass": 0}

    def add_blocks(self, layout):
        pass

    def residual(self, ev):
        return None

    def jacobian(self, ev, blocks):
        return None

    def mass(self, ev, blocks):
        return None

    def dparam(self, ev, name):
        return None


class FluidEffect(Effect):
    """A term of the fluid equations, given by its element arrays on each element set:
    momentum(ev, s) (ne, 6, 2) and continuity(ev, s) (ne, 3), either may be None."""

    def momentum(self, ev, s):
        return None

    def continuity(self, ev, s):
        return None

    def _sum(self, ev, full):
        R = None
        for name, s in ev.states.items():
            st = ev.model.sets[name]
            parts = [(st["Eu"] if full else st["Tu"], self.momentum(ev, s))]
            if not full:
                parts.append((st["Tp"], self.continuity(ev, s)))
            for T, r in parts:
                if r is not None:
                    R = T @ r.reshape(-1) if R is None else R + T @ r.reshape(-1)
        return R

    def residual(self, ev):
        return self._sum(ev, full=False)

    def full_momentum(self, ev):
        """The momentum rows at every velocity node, Dirichlet ones included (2 nV)."""
        r = self._sum(ev, full=True)
        return 0.0 if r is None else r
