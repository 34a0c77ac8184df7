"""Virtual shear test: a blade cuts half a bulb lying cut face down on the base platform.

Geometry (SI, z up): the base platform's top face is z = 0; the half bulb (``Specimen.half()``,
cut through the central groove plane, cut face down) is centred on x = y = 0 with its lowest
sphere touching z = 0. The blade (``demcal.tools``: flat, arc, oblique, or an imported mesh) lies
in the plane x = 0 with its edge lowest, centred on x = y = 0; the lowest point of its edge over
the specimen's footprint starts ``start_gap_mm`` above the settled specimen's highest point. It
moves along −z at ``speed_mm_per_min × speed_factor`` for ``travel_mm`` or, by default, until
that point is ``end_gap_mm`` above the base (default one mean sphere diameter).

Slicing (``slice_push_ratio`` ξ > 0, docs/blades.md): the blade also moves along +y at ξ times
the cutting speed, starting ``ξ·travel/2`` on the −y side, so its centre passes over the
specimen's centre half-way down; the blade must be long enough to cover the specimen's
footprint for the whole stroke (:func:`demcal.tools.kinematics.required_length`). The lowest
point of the edge over the footprint then changes along the stroke; the travel is the
normal displacement at which it first reaches ``end_gap`` above the base.

Stop after break (``stop_after_break``): the stroke ends once no sphere lies in the region the
edge still sweeps, the force on the blade is below ``trigger_force_N`` and the specimen is at
rest; the indices are taken over the full stroke with a zero-force tail.

Cut through (``cut_through``): the platform is slotted under the blade's plane and the stroke
goes on until the highest point of the edge over the footprint reaches the platform's top, so
an arc or oblique edge cuts the whole section (docs/blades.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from demcal.errors import ParameterError
from demcal.experiments import _adapters as ad
from demcal.experiments import cutting
from demcal.experiments.base import VirtualTest
from demcal.experiments.indices import shear_indices


def place_on_base(spec: Any) -> Any:
    """The specimen translated so its x–y bounding-box centre is on x = y = 0 and its lowest
    sphere bottom ``min(z − R)`` is at z = 0 (the base's top)."""
    p = np.asarray(spec.positions, dtype=np.float64)
    r = np.asarray(spec.radius, dtype=np.float64)
    lo = (p[:, :2] - r[:, None]).min(axis=0)
    hi = (p[:, :2] + r[:, None]).max(axis=0)
    offset = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -float(np.min(p[:, 2] - r))])
    return ad.translated(spec, offset)


#: a bond that breaks more than this below the blade's edge broke ahead of it (m): half a mean
#: sphere diameter of the paper-size bulb, so a bond crushed under the edge does not count
AHEAD_MARGIN_M = 1.0e-3


class ShearTest(VirtualTest):
    """Half bulb on the base, blade descending in the plane x = 0 (see the module docstring)."""

    kind = "shear"
    tool_name = "blade"

    end_gap = 0.0

    #: set by :meth:`edge_span`: the edge profile, the start offset along y and the travel
    _plan: dict[str, Any] | None = None

    def prepare_specimen(self, specimen: Any) -> Any:
        half = place_on_base(specimen.half())
        gap = self.config.si.end_gap
        self.end_gap = 2.0 * float(np.mean(half.radius)) if gap is None else gap
        return half

    def tool_mesh(self) -> Any:
        return ad.blade_trimesh(self.config)

    def travel(self, top: float, lead: float, lag: float) -> float:
        """``travel_mm``, or until the lowest point of the edge over the footprint is
        ``end_gap`` above the base: ``top + start_gap − end_gap`` (``end_gap``: ``end_gap_mm``
        or one mean sphere diameter). Where an arc or oblique edge is higher (by up to
        ``lag − lead``) a strip of that height stays uncut, as on the texture analyzer, whose
        blade stops at the platform; driving the higher parts down too would push the lowest
        part through the base and crush the spheres there."""
        si = self.config.si
        if si.travel is not None:
            return si.travel
        if self.config.test.cut_through and (self._plan is None or self._plan["xi"] == 0.0):
            # the highest point of the edge over the footprint down to the platform's top
            return top + si.start_gap + (lag - lead)
        if self._plan is not None and self._plan["xi"] > 0.0:
            # the settled top, with the start offset planned on the specimen as placed
            self._plan["travel"] = self._plan["solve"](self._plan["y_start"], top)
            return self._plan["travel"]
        return top + si.start_gap - self.end_gap

    def edge_profile(self, tool: Any) -> dict[str, Any]:
        """The edge in the blade frame: ``h(y)`` (m above the blade's lowest point, a callable
        of the blade-frame y), ``half_length`` and ``x_range`` (m). Built-in blades: from
        ``demcal.tools.edge_height``; an imported mesh: the lowest vertex in each of 50 bins of
        y over its length (linear between bin centres; the mesh's lowest point in a bin with
        no vertex)."""
        from demcal import tools

        blade = self.config.test.blade
        v = np.asarray(tool.vertices)
        if blade in tools.BLADES:
            g = tools.blade_geometry_mm(**self.config.test.tool_geometry)
            z_min = float(
                np.min(tools.edge_height(blade, np.linspace(-g.length / 2, g.length / 2, 2001), g))
            )

            def h(y: np.ndarray) -> np.ndarray:
                return tools.edge_height(blade, y, g) - z_min

            return {
                "h": h,
                "half_length": g.length / 2,
                "x_range": g.x_range,
                "geometry": g,
                "body_m": float(v[:, 2].max() - v[:, 2].min()),  # edge to top (m)
            }
        z0 = float(v[:, 2].min())
        y_lo, y_hi = float(v[:, 1].min()), float(v[:, 1].max())
        edges = np.linspace(y_lo, y_hi, 51)
        mids = 0.5 * (edges[1:] + edges[:-1])
        hb = []
        for a, b in zip(edges[:-1], edges[1:]):
            sel = (v[:, 1] >= a) & (v[:, 1] <= b)
            hb.append(float(v[sel, 2].min()) - z0 if np.any(sel) else 0.0)
        hb_a = np.asarray(hb)
        c = 0.5 * (y_lo + y_hi)

        def h_mesh(y: np.ndarray) -> np.ndarray:
            return np.interp(np.asarray(y) + c, mids, hb_a)

        return {
            "h": h_mesh,
            "half_length": 0.5 * (y_hi - y_lo),
            "x_range": (float(v[:, 0].min()), float(v[:, 0].max())),
            "geometry": None,
            "y_centre": c,
            "body_m": float(v[:, 2].max()) - z0,
        }

    def edge_span(self, spec: Any, tool: Any) -> tuple[float, float]:
        """Edge height over the specimen's y-extent: from ``demcal.tools.edge_height`` for the
        built-in blades; for an imported mesh, from the lowest vertex in each of 50 bins of y
        (the whole mesh's lowest point where a bin holds no vertex). When slicing, over the
        part of the edge above the footprint at the start (the blade shifted by
        ``−ξ·travel/2``), and the travel is planned here (:meth:`_plan_slicing`)."""
        p, r = np.asarray(spec.positions), np.asarray(spec.radius)
        y_lo, y_hi = float(np.min(p[:, 1] - r)), float(np.max(p[:, 1] + r))
        y = np.linspace(y_lo, y_hi, 201)
        blade = self.config.test.blade
        from demcal import tools

        xi = float(self.config.test.slice_push_ratio)
        prof = self.edge_profile(tool)
        self._plan = {"xi": xi, "profile": prof, "y_start": 0.0, "footprint": (y_lo, y_hi)}
        if xi > 0.0:
            return self._plan_slicing(spec, prof, y, xi)
        if blade in tools.BLADES:
            g = tools.blade_geometry_mm(**self.config.test.tool_geometry)
            h = tools.edge_height(blade, y, g)
            h = h - float(
                np.min(tools.edge_height(blade, np.linspace(-g.length / 2, g.length / 2, 2001), g))
            )
        else:
            v = np.asarray(tool.vertices)
            z0 = float(v[:, 2].min())
            edges = np.linspace(y_lo, y_hi, 51)
            h = []
            for a, b in zip(edges[:-1], edges[1:]):
                sel = (v[:, 1] >= a) & (v[:, 1] <= b)
                h.append(float(v[sel, 2].min()) - z0 if np.any(sel) else 0.0)
            h = np.asarray(h)
        return float(np.min(h)), float(np.max(h))

    def _plan_slicing(
        self, spec: Any, prof: dict[str, Any], y: np.ndarray, xi: float
    ) -> tuple[float, float]:
        """Start offset and travel of a slicing stroke. With the blade shifted by ``y_s`` and
        moved by ``(ξ d, −d)``, the lowest edge point over the footprint is
        ``z_low(d) = z0 − d + m(d)``, ``m(d) = min_y h(y − y_s − ξ d)``; ``z0`` puts
        ``z_low(0)`` at ``start_gap`` above the top, and the travel is the first ``d`` with
        ``z_low(d) = end_gap`` (``travel_mm`` when given); ``y_s = −ξ·travel/2`` (three fixed-point
        passes). Refuses a blade too short to cover the footprint for the whole stroke."""
        from demcal.tools.kinematics import required_length

        si = self.config.si
        p, r = np.asarray(spec.positions), np.asarray(spec.radius)
        top_guess = float(np.max(p[:, 2] + r))
        h, half = prof["h"], prof["half_length"]
        hmax = float(np.max(h(np.linspace(-half, half, 2001))))

        c = float(prof.get("y_centre", 0.0))

        def m(d: np.ndarray, ys: float) -> np.ndarray:
            yb = y[None, :] - ys - c - xi * np.asarray(d)[:, None]
            return h(np.clip(yb, -half, half).ravel()).reshape(yb.shape).min(axis=1)

        through = bool(self.config.test.cut_through)

        def high(d: np.ndarray, ys: float) -> np.ndarray:
            yb = y[None, :] - ys - c - xi * np.asarray(d)[:, None]
            return h(np.clip(yb, -half, half).ravel()).reshape(yb.shape).max(axis=1)

        def solve(ys: float, top: float) -> float:
            if si.travel is not None:
                return si.travel
            if through:  # the highest edge point over the footprint down to the platform's top
                total = top + si.start_gap
                d = np.linspace(0.0, total + 2.0 * hmax, 4001)
                zl = -d + high(d, ys) - m(np.zeros(1), ys)[0] + total
            else:
                total = top + si.start_gap - self.end_gap
                d = np.linspace(0.0, total + hmax, 4001)
                zl = -d + m(d, ys) - m(np.zeros(1), ys)[0] + total  # height above end_gap
            below = np.flatnonzero(zl <= 0.0)
            if below.size == 0:
                return float(d[-1])
            k = int(below[0])
            if k == 0:
                return 0.0
            return float(d[k - 1] + zl[k - 1] / (zl[k - 1] - zl[k]) * (d[k] - d[k - 1]))

        ys, travel = 0.0, 0.0
        for _ in range(3):
            travel = solve(ys, top_guess)
            ys = -0.5 * xi * travel
        y_lo, y_hi = float(y[0]) - c, float(y[-1]) - c
        # L/2 >= y_hi + ξT/2 (start) and >= ξT/2 - y_lo (end); required_length for a centred
        # footprint
        need = required_length(2.0 * max(y_hi, -y_lo), travel, xi)
        if ys + half < y_hi or ys + xi * travel - half > y_lo:
            raise ParameterError(
                "test.tool_geometry.length_mm",
                2.0 * half * 1e3,
                f">= {need * 1e3:.4g} mm: the blade must cover the specimen's footprint "
                f"({(y_hi - y_lo) * 1e3:.4g} mm) for the whole stroke while it slides "
                f"{xi * travel * 1e3:.4g} mm (slice_push_ratio = {xi:g})",
                "lengthen the blade or lower test.slice_push_ratio",
            )
        mm0 = m(np.zeros(1), ys)[0]
        self._plan.update({"y_start": ys, "travel": travel, "solve": solve})
        h_fp = h(np.clip(y - ys - c, -half, half))
        return float(mm0), float(np.max(h_fp))

    def platform_geometry(self, spec: Any) -> Any:
        """``cut_through``: the platform slotted under the blade's plane, the slot
        ``slot_width_mm`` wide (default twice the blade's larger half-extent across its plane
        + 0.4 mm) and the plate 5 mm thicker than the edge's rise along the blade, so the edge
        never reaches the slot's bottom. Refuses a slot the blade does not fit or a sphere
        falls through (as wide as the smallest sphere's diameter)."""
        t = self.config.test
        if not t.cut_through:
            return None
        from demcal.tools import PlatformGeometry

        tool = self.tool_mesh()
        v = np.asarray(tool.vertices)
        half_x = float(max(abs(v[:, 0].min()), abs(v[:, 0].max())))
        slot = 2.0 * half_x + 0.4e-3 if t.slot_width_mm is None else t.slot_width_mm * 1e-3
        if slot <= 2.0 * half_x:
            raise ParameterError(
                "test.slot_width_mm", slot * 1e3, f"> {2e3 * half_x:.4g} mm (the blade must fit)"
            )
        d_min = 2.0 * float(np.min(spec.radius))
        if slot >= d_min:
            raise ParameterError(
                "test.slot_width_mm",
                slot * 1e3,
                f"< {d_min * 1e3:.4g} mm, the smallest sphere's diameter (it would fall through)",
                "a thinner blade, or cut_through = false",
            )
        rise = float(v[:, 2].max() - v[:, 2].min())
        return PlatformGeometry(thickness=max(5e-3, rise + 5e-3), slot_width=slot)

    def _tool_motion(self, speed: float, travel: float) -> tuple[tuple[float, float, float], float]:
        """``(0, ξ v, −v)`` and the start offset ``−ξ·travel/2`` (m) along y."""
        xi = float(self.config.test.slice_push_ratio)
        if xi == 0.0:
            return (0.0, 0.0, -speed), 0.0
        ys = self._plan["y_start"] if self._plan is not None else -0.5 * xi * travel
        if self._plan is not None:
            self._plan["y_start"] = ys
        return (0.0, xi * speed, -speed), ys

    # ------------------------------------------------------------------ stop after break

    def loading_started(self, sim: Any) -> None:
        """Keep the settled spheres (for the cut area and the rest criterion) and the step."""
        st = sim.state
        self.settled_positions = (np.array(st.positions, copy=True), np.array(st.radius, copy=True))
        self.settled_top = float(np.max(st.positions[:, 2] + st.radius))
        self._dt = ad.time_step(sim)
        b = sim.bonds
        self._bonds0 = (
            None
            if b is None
            else (len(st.radius), np.array(b.pairs, copy=True), np.array(b.intact, copy=True))
        )

    #: with ``stop_after_break``, the stop rule is checked every this many recorder samples
    STOP_CHECK_SAMPLES = 10

    def check_every(self, quantum: int) -> int | None:
        """With ``stop_after_break``: every :data:`STOP_CHECK_SAMPLES` samples (0.1 mm of
        travel at the default ``record_interval_mm``)."""
        return self.STOP_CHECK_SAMPLES * quantum if self.config.test.stop_after_break else None

    def stroke_done(self, sim: Any, t_phase: float) -> bool:
        """``stop_after_break``: True once (1) the force on the blade, ``|F|``, is below
        ``trigger_force_N`` and (2) no sphere can meet the blade before the end of the stroke:
        none lies in the region the blade, edge to top, still sweeps (:func:`demcal.tools.
        kinematics.swept_mask` with ``body_height``; a loose sphere leaning on a face would
        put force on the blade after the stop, which the zero tail leaves out) even with its
        radius grown by its reach ``|v_i| τ`` at its present speed
        over the remaining stroke time ``τ = (d_end − d) / v`` — the specimen is at rest
        relative to what is left of the stroke. (A kinetic-energy threshold does not work: the
        loose spheres of a cut keep ~10³ times the settling tolerance, docs/blades.md.)"""
        t = self.config.test
        if not t.stop_after_break or self._plan is None:
            return False
        from demcal.tools.kinematics import swept_mask

        walls = {w.name: w for w in sim.walls}
        tool = walls[self.tool_name]
        if float(np.linalg.norm(tool.force)) >= t.trigger_force_N:
            return False
        travel = self._plan.get("travel_m")
        if travel is None:
            return False
        st = sim.state
        v = self.config.si.tool_speed
        d = v * t_phase
        tau = max(travel - d, 0.0) / v
        reach = np.asarray(st.radius) + np.linalg.norm(np.asarray(st.velocities), axis=1) * tau
        prof = self._plan["profile"]
        ahead = swept_mask(
            st.positions,
            reach,
            prof["h"],
            prof["half_length"],
            prof["x_range"],
            (self._plan["y_start"] + float(prof.get("y_centre", 0.0)), self.tool_start_z),
            d,
            travel,
            self._plan["xi"],
            body_height=float(prof.get("body_m", 0.0)),
        )
        return not bool(np.any(ahead))

    def tool_motion(self, speed: float, travel: float) -> tuple[tuple[float, float, float], float]:
        if self._plan is not None:
            self._plan["travel_m"] = travel
        return self._tool_motion(speed, travel)

    def _zero_tail(self, curve: dict[str, np.ndarray], travel: float) -> dict[str, np.ndarray]:
        """The curve of a stopped stroke continued with zero force to the full stroke: samples
        at the last sampling period until the step where the full stroke would end (the
        recorder's last sample), displacement ``v t``, every other column held."""
        t = np.asarray(curve["time_s"])
        if self.stopped_at_s is None or t.size < 2:
            return curve
        v = self.config.si.tool_speed
        dt = self._dt
        t_end = np.ceil(travel / v / dt - 1e-9) * dt
        period = float(t[-1] - t[-2])
        n = int(np.ceil((t_end - t[-1]) / period - 1e-9))
        if n <= 0:
            return curve
        tail = t[-1] + period * np.arange(1, n + 1)
        tail[-1] = t_end
        out = {}
        for k, col in curve.items():
            col = np.asarray(col)
            if k == "time_s":
                out[k] = np.concatenate([col, tail])
            elif k == "displacement_m":
                out[k] = np.concatenate([col, v * tail])
            elif k == "tangential_displacement_m":
                out[k] = np.concatenate([col, self.config.test.slice_push_ratio * v * tail])
            elif k.endswith("force_N"):
                out[k] = np.concatenate([col, np.zeros(n)])
            else:
                out[k] = np.concatenate([col, np.full(n, col[-1])])
        return out

    def indices(self, curve: dict[str, np.ndarray], travel: float) -> dict[str, Any]:
        t = self.config.test
        if curve["force_N"].size == 0:
            return {"max_force_N": None, "mean_force_N": None}
        stopped = getattr(self, "stopped_at_s", None)
        full = self._zero_tail(curve, travel)
        end = travel if self.config.si.travel is None else None
        out = shear_indices(
            full["displacement_m"],
            full["force_N"],
            full["time_s"],
            trigger_force_N=t.trigger_force_N,
            end_displacement_m=None if end is None else end * (1.0 - 1e-9),
            drop_fraction=t.rupture_drop_fraction,
            window_m=self.config.si.rupture_window,
            min_prominence_N=t.rupture_min_prominence_N,
        )
        v = self.config.si.tool_speed
        out["stroke_stopped_at_m"] = None if stopped is None else float(v * stopped)
        out["stroke_fraction_run"] = 1.0 if stopped is None else float(v * stopped / travel)
        return out

    def state_indices(
        self, sim: Any, curve: dict[str, np.ndarray], broken: dict[str, Any], travel: float
    ) -> dict[str, Any]:
        """The cutting indices (:mod:`demcal.experiments.cutting`): the stroke's maximum and
        mean force, its work, the cut area of the settled specimen's section by the blade
        plane (the strip below the edge's final position left out), the specific cutting
        energy, the damage away from the cut plane and the fragments of the final state."""
        if curve["force_N"].size == 0 or self._plan is None:
            return {}
        prof = self._plan["profile"]
        g = prof.get("geometry")
        x_lo, x_hi = prof["x_range"]
        thickness = float(x_hi - x_lo)
        x_plane = 0.0
        st0 = getattr(self, "settled_positions", None)
        pos = np.asarray(sim.state.positions) if st0 is None else st0[0]
        rad = np.asarray(sim.state.radius) if st0 is None else st0[1]
        xi = self._plan["xi"]
        ys = self._plan["y_start"] + float(prof.get("y_centre", 0.0))
        z0 = self.tool_start_z
        h, half = prof["h"], prof["half_length"]

        def bottom(y: np.ndarray) -> np.ndarray:
            """Lowest edge height reached over column y during the stroke (m)."""
            d = np.linspace(0.0, travel, 257)
            u = y[:, None] - ys - xi * d[None, :]
            z = z0 - d[None, :] + h(np.clip(u, -half, half).ravel()).reshape(u.shape)
            z = np.where(np.abs(u) <= half, z, np.inf)
            return z.min(axis=1)

        area = cutting.cut_area(pos, rad, bottom, x_plane)
        dmg = cutting.damage(
            broken["position_m"], thickness, float(np.mean(rad)), x_plane + 0.5 * (x_lo + x_hi)
        )
        # pieces of the network intact at the start of loading less the bonds broken since
        # (a break time is set once, when a bond fails): a piece that leaves the domain and is
        # removed still counts, so the count does not depend on how long the stroke goes on
        b0 = getattr(self, "_bonds0", None)
        if b0 is not None and sim.bonds is not None:
            n0, pairs0, intact0 = b0
            kept = intact0 & ~np.isfinite(np.asarray(sim.bonds.break_time, dtype=np.float64))
            frag = cutting.fragments(n0, pairs0, kept)
        else:
            frag = cutting.fragments(len(sim.state.radius), np.zeros((0, 2)), np.zeros(0))
        full = self._zero_tail(curve, travel)
        out = cutting.cutting_indices(full, travel, area, dmg, frag)
        out["slice_push_ratio"] = xi
        out["blade_thickness_m"] = thickness
        if g is not None:
            out["blade_edge_angle_deg"] = float(np.degrees(g.edge_angle))
            out["blade_bevel_angle_deg"] = float(np.degrees(g.bevel_angle))
        return out

    def bond_indices(self, broken: dict[str, Any]) -> dict[str, Any]:
        """Where bonds broke relative to the blade (m): median and 90th percentile of |x| of the
        break positions (x = 0 is the blade plane); and whether the crack runs ahead of the
        edge: ``broken_bond_ahead_fraction``, the fraction of breaks more than
        :data:`AHEAD_MARGIN_M` below the blade's lowest point at the moment of breaking, and
        ``broken_bond_median_depth_below_edge_m`` (negative: above the edge)."""
        pos = np.asarray(broken["position_m"])
        out: dict[str, Any] = {
            "broken_bond_median_abs_x_m": None,
            "broken_bond_p90_abs_x_m": None,
            "broken_bond_ahead_fraction": None,
            "broken_bond_median_depth_below_edge_m": None,
        }
        if pos.size == 0:
            return out
        ax = np.abs(pos[:, 0])
        out["broken_bond_median_abs_x_m"] = float(np.median(ax))
        out["broken_bond_p90_abs_x_m"] = float(np.percentile(ax, 90))
        z0 = getattr(self, "tool_start_z", None)
        if z0 is not None:
            edge = z0 - self.config.si.tool_speed * np.asarray(broken["time_s"])
            depth = edge - pos[:, 2]
            out["broken_bond_ahead_fraction"] = float(np.mean(depth > AHEAD_MARGIN_M))
            out["broken_bond_median_depth_below_edge_m"] = float(np.median(depth))
        return out
