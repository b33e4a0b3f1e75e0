"""Seeing the flow: streamlines and pressure contours on the deformed mesh (matplotlib), and
VTK files of the same fields for ParaView (meshio; a .pvd series for time-dependent results).

The fields live on the P2 velocity nodes of the reference mesh, moved by the spine map of
the wall (channel.layout: every node's displacement is S q).  The pressure is P1: its
vertex values, and at the mid-edge nodes the mean of the edge's two vertices (exact for a
linear field).  A perturbation (an eigenvector, or the real part of phi e^{i theta}) is
drawn on the geometry of its base state: its own mesh displacement is a field like the
others (point data "displacement"), so that the picture does not mix two amplitudes.

matplotlib is imported only when a figure is drawn (the command line loads this module).
"""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import numpy as np

DEFAULT_X_RANGE = (-2.0, 12.0)      # the collapsible segment 0 <= x <= 5 and what follows it


def fields(channel, U, perturbation=False):
    """Fields of the state (or perturbation) U at the P2 nodes: displacement (2, nV),
    velocity (2, nV) and pressure (nV,).  A perturbation has no inlet flow (its velocity
    is zero on every Dirichlet boundary)."""
    model = channel.model
    U = np.asarray(U)
    u, p, q = model.split(U)[:3]
    if perturbation:
        u = u - model.u_inlet
    disp = ((model.S @ q).reshape(2, model.nV) if model.elastic
            else np.zeros((2, model.nV), dtype=u.dtype))
    ed = model.V.element_dofs
    pressure = np.zeros(model.nV, dtype=np.result_type(p, float))
    n_vertices = channel.cmesh.mesh.p.shape[1]
    pressure[:n_vertices] = p[:n_vertices]
    for mid, (a, b) in zip((3, 4, 5), ((0, 1), (1, 2), (2, 0))):   # mid-edge nodes (VTK order)
        pressure[ed[mid]] = 0.5 * (pressure[ed[a]] + pressure[ed[b]])
    return disp, u, pressure


def mode_state(channel, phi, theta=0.0, amplitude=None):
    """Re(phi e^{i theta}) as a real perturbation vector, scaled so that the largest wall
    displacement of the mode (the modulus over the beam's displacement dofs, the same
    measure as bifurc.cycles.start_state) is `amplitude` (None: phi as it is)."""
    phi = np.asarray(phi)
    v = np.real(phi * np.exp(1j * theta))
    if amplitude is None:
        return v
    model = channel.model
    size = np.abs(phi[model.b_slice][::2]).max() if model.elastic else np.abs(phi).max()
    return (amplitude / size) * v if size > 0 else v


def _triangulation(channel, disp):
    import matplotlib.tri as mtri
    mesh = channel.cmesh.mesh
    nv = mesh.p.shape[1]
    x, y = mesh.p[0] + disp[0, :nv], mesh.p[1] + disp[1, :nv]
    return mtri.Triangulation(x, y, mesh.t.T)


def streamfunction(channel, geometry, u, x_range, nx=700, ny=120):
    """(X, Y, psi) on a grid over x_range: psi = int_0^y u_x dy' up each column (the lower
    wall y = 0 is a streamline, psi = 0 there; the upper wall carries the flux, 1 for a
    state), masked outside the deformed channel.  Its contours are the streamlines, closed
    eddies included."""
    return _streamfunction_on(_triangulation(channel, geometry), u, x_range, nx, ny)


def _streamfunction_on(tri, u, x_range, nx=700, ny=120):
    import matplotlib.tri as mtri
    nv = tri.x.size
    gx = np.linspace(x_range[0], x_range[1], nx)
    gy = np.linspace(0.0, float(tri.y.max()), ny)
    X, Y = np.meshgrid(gx, gy)
    ux = mtri.LinearTriInterpolator(tri, np.real(u[0, :nv]))(X, Y)
    inside = ~np.ma.getmaskarray(ux)
    f = np.where(inside, np.ma.filled(ux, 0.0), 0.0)
    psi = np.concatenate([np.zeros((1, nx)), np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(gy)[:, None], axis=0)])
    return X, Y, np.ma.masked_where(~inside, psi)


def _draw(ax, channel, geometry, u, pressure, x_range, title, perturbation):
    tri = _triangulation(channel, geometry)
    nv = tri.x.size
    pv = np.real(pressure[:nv])
    shown = (tri.x >= x_range[0]) & (tri.x <= x_range[1])
    lo, hi = float(pv[shown].min()), float(pv[shown].max())
    if perturbation:
        lo, hi = -max(abs(lo), abs(hi)), max(abs(lo), abs(hi))
    cs = ax.tricontourf(tri, pv, levels=np.linspace(lo, hi, 25) if hi > lo else 25,
                        cmap="RdBu_r" if perturbation else "viridis", extend="both")
    ax.figure.colorbar(cs, ax=ax, shrink=0.9, pad=0.01, label="pressure" + (" perturbation" if perturbation else ""))
    X, Y, psi = _streamfunction_on(tri, u, x_range)
    if perturbation:
        m = float(np.abs(psi).max()) or 1.0
        levels = np.linspace(-m, m, 16)[1:-1]      # an even count: no level at 0 (noise)
    else:                     # the flux splits into tenths; a few levels beyond show eddies
        levels = np.concatenate([[-0.02, -0.01, -0.002], np.linspace(0.0, 1.0, 11)[1:-1], [1.002, 1.01, 1.02]])
    ax.contour(X, Y, psi, levels=levels, colors="k", linewidths=0.6)
    mesh = channel.cmesh.mesh
    top = np.flatnonzero(np.isclose(mesh.p[1], 1.0))
    top = top[np.argsort(tri.x[top])]
    ax.plot(tri.x[top], tri.y[top], color="0.1", linewidth=1.6)
    ax.axhline(0.0, color="0.1", linewidth=1.6)
    ax.set_xlim(*x_range)
    ax.set_ylim(-0.03, float(tri.y.max()) + 0.03)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(title, fontsize=9)


def plot_flow(channel, U, path=None, mode=None, x_range=DEFAULT_X_RANGE, title=None):
    """Streamlines and pressure contours of the state U on its deformed mesh; with `mode`
    (a complex eigenvector at U) the real and imaginary parts of the perturbation, drawn
    on U's geometry, one panel each.  Writes `path` (png, pdf, svg) when given; returns
    the matplotlib Figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    if not (len(x_range) == 2 and x_range[0] < x_range[1]):
        raise ValueError(f"x_range must be (x0, x1) with x0 < x1 (got {x_range!r})")
    geometry, u, p = fields(channel, U)
    head = (title + ": ") if title else ""
    panels = [(u, p, head + "streamlines and pressure", False)]
    if mode is not None:
        _, ur, pr = fields(channel, np.real(mode), perturbation=True)
        _, ui, pi = fields(channel, np.imag(mode), perturbation=True)
        panels = [(ur, pr, head + "eigenvector, real part: perturbation streamlines and pressure", True),
                  (ui, pi, head + "eigenvector, imaginary part", True)]
    fig = Figure(figsize=(12, 2.6 * len(panels) + 0.4))
    FigureCanvasAgg(fig)
    for k, (uu, pp, text, pert) in enumerate(panels):
        _draw(fig.add_subplot(len(panels), 1, k + 1), channel, geometry, uu, pp, x_range, text, pert)
    fig.tight_layout()
    if path is not None:
        fig.savefig(os.fspath(path), dpi=130)
    return fig


def _mesh_cells(channel):
    return [("triangle6", np.asarray(channel.model.V.element_dofs.T, dtype=np.int64))]


def _points(channel, disp):
    xy = channel.model.V.doflocs + disp
    return np.column_stack([xy[0], xy[1], np.zeros(xy.shape[1])])


def _vec3(v):
    return np.column_stack([v[0], v[1], np.zeros(v.shape[1])])


def write_vtu(channel, U, path, base=None):
    """The state U as a VTK unstructured grid (quadratic triangles on the P2 nodes, moved by
    the wall): point data velocity, pressure, displacement.  With `base`, U is a
    perturbation of that state: the points are the base's, U's fields are point data."""
    import meshio
    if base is None:
        disp, u, p = fields(channel, U)
        extra = {}
    else:
        disp, _, _ = fields(channel, base)
        d, u, p = fields(channel, U, perturbation=True)
        extra = {"displacement_perturbation": _vec3(d)}
    mesh = meshio.Mesh(_points(channel, disp), _mesh_cells(channel),
                       point_data={"velocity": _vec3(u), "pressure": p, "displacement": _vec3(disp), **extra})
    meshio.write(os.fspath(path), mesh, file_format="vtu")
    return os.fspath(path)


def write_series(channel, states, times, path):
    """A time series of states (a cycle over a period, an eigenvector's animation) as
    `path` (.pvd) and one .vtu per frame beside it (stem_0000.vtu, ...): the points move
    with each frame's wall."""
    path = os.fspath(path)
    if not path.endswith(".pvd"):
        raise ValueError(f"a time series is written as .pvd (got {path!r})")
    if len(states) != len(times) or not len(states):
        raise ValueError(f"states and times must have the same, non-zero length "
                         f"(got {len(states)} and {len(times)})")
    stem = os.path.splitext(path)[0]
    rows = []
    for k, (U, t) in enumerate(zip(states, times)):
        frame = f"{stem}_{k:04d}.vtu"
        write_vtu(channel, U, frame)
        rows.append(f'    <DataSet timestep="{float(t):.10g}" part="0" file={quoteattr(os.path.basename(frame))}/>')
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
            + "\n".join(rows) + "\n  </Collection>\n</VTKFile>\n")
    with open(path, "w") as f:
        f.write(text)
    return path


def mode_frames(channel, base, phi, omega, frames=24, amplitude=0.02):
    """(states, times) of base + Re(A phi e^{i omega t}) over one period 2 pi / omega: the
    linear mode's motion, its largest wall displacement `amplitude` (a picture, not a
    solution: the nonlinear cycle of that size differs at second order)."""
    if not omega > 0:
        raise ValueError(f"omega must be > 0 for an animation over a period (got {omega!r})")
    if not (isinstance(frames, int) and frames >= 2):
        raise ValueError(f"frames must be an integer >= 2 (got {frames!r})")
    period = 2 * np.pi / omega
    times = period * np.arange(frames) / frames
    states = [np.asarray(base) + mode_state(channel, phi, omega * t, amplitude) for t in times]
    return states, times


def to_vtk(channel, U, path, mode=None, omega=None, frames=24, amplitude=0.02, times=None):
    """ParaView files of a result: one state (path .vtu); a time series of states with
    `times` (path .pvd); or, with `mode` and `omega`, the eigenvector's animation over a
    period on the state U (path .pvd: mode_frames)."""
    if mode is not None:
        states, ts = mode_frames(channel, U, mode, omega, frames, amplitude)
        return write_series(channel, states, ts, path)
    if times is not None:
        return write_series(channel, list(U), list(times), path)
    return write_vtu(channel, U, path)
