"""The erase step's variants: the full method and the removal table's baselines.

One table (:data:`VARIANTS`) says, per variant, what it needs (the stage-one field, another
variant's renders), what it does (:mod:`nerase.steps.erase` branches on it), which of the config's
``removal.inpaint`` options it reads (:meth:`EraseVariant.options`, a rule's params) and its rows
in the removal table (the method keys of ``removal/metrics.json``, :meth:`EraseVariant.label`).

Light on purpose (the standard library only): the workflow reads it when it starts, and scene
discovery builds the removal table's rows from it.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The method (NeRaser): its stage-two field is the scene without the object.
METHOD = "method"

#: The keys of the config's ``removal.inpaint`` section, in the order a variant's options list them.
INPAINT_KEYS = ("method", "model", "radius", "box_margin", "rest", "depth_weight", "nsa_paint")


@dataclass(frozen=True)
class EraseVariant:
    """One way of erasing the object: what it is, what it needs and what it does."""

    #: the folder under ``erased/`` and the ``kind`` of its report
    name: str
    #: its row in the removal table when its erased frames are scored (a key of metrics.json)
    erased_label: str
    #: its row when its stage-two field's renders are scored (a key of metrics.json)
    stage2_label: str
    #: the stage-one field renders the masked pixels with the object boxes skipped (needs the
    #: geometry folder and the stage-one checkpoint); False: 2D inpainting of the whole mask
    field: bool = False
    #: the variant whose field renders (``erased/NAME/field/FRAME.npz``) this one reuses instead of
    #: rendering again (it skips the same boxes); None: it renders its own
    renders_from: str | None = None
    #: masked pixels take the colours of the other photos that saw the surface behind the object
    reproject: bool = False
    #: the support plane is used (the geometry step's box stands on it and the reprojection is
    #: bounded by it); False: the occupancy's principal-axes box grown on every side, and no plane
    plane: bool = True
    #: the boxes it skips: ``plane`` (the geometry step's boxes standing on the support plane,
    #: ``box.json`` with ``nsa.json``) or ``principal`` (the occupancy's principal-axes boxes grown
    #: on every side, ``box_pca.json`` with their never-seen areas ``nsa_pca.json``)
    box: str = "plane"
    #: each never-seen area is painted once and carried to every frame by the plane's homography;
    #: False (or a scene without a plane): what no photo saw is painted in each frame
    carry: bool = False
    #: what no photo saw outside the never-seen areas, forced (``inpaint``: painted in each frame);
    #: None: the config's ``removal.inpaint.rest`` (``inpaint``, the default; ``carry``: painted once
    #: and carried by depth)
    rest: str | None = None

    def rest_mode(self, opts: dict) -> str:
        """How it fills what no photo saw: ``carry`` (painted once, carried to the other frames by
        depth), ``inpaint`` (painted in each frame) or ``field`` (the skip render's colours)."""
        return self.rest or opts.get("rest", "inpaint")

    @property
    def keeps_renders(self) -> bool:
        """Its field renders are written to ``field/FRAME.npz``: another variant reuses them."""
        return any(v.renders_from == self.name for v in VARIANTS.values())

    @property
    def paints(self) -> bool:
        """It inpaints in 2D (``removal.inpaint`` method, model, radius): the whole mask without
        the field, or, after the reprojection, what no photo saw (carried or per frame)."""
        return not self.field or self.reproject

    @property
    def inpaint_keys(self) -> tuple[str, ...]:
        """The ``removal.inpaint`` options it reads: ``box_margin`` when it renders the field
        (the skip boxes grow by it), ``method``, ``model`` and ``radius`` when it paints, ``rest``
        when it reprojects and does not force it (what no photo saw: carried, painted per frame or
        the field's), ``depth_weight`` (the patch painter's depth term, in the paintings that are
        carried: the never-seen areas, and what no photo saw with ``rest: carry``) when it
        reprojects, ``nsa_paint`` (where a never-seen area is painted) when it carries them."""
        used = {"box_margin": self.field, "method": self.paints, "model": self.paints, "radius": self.paints,
                "rest": self.reproject and self.rest is None,
                "depth_weight": self.reproject, "nsa_paint": self.carry}
        return tuple(k for k in INPAINT_KEYS if used[k])

    def options(self, inpaint: dict) -> dict:
        """The part of ``inpaint`` (the config's ``removal.inpaint``) it reads, the keys it sets."""
        return {k: inpaint[k] for k in self.inpaint_keys if k in inpaint}

    def label(self, output: str) -> str:
        """Its removal-table row for ``output``: ``erased`` (its frames) or ``stage2`` (its field)."""
        return {"erased": self.erased_label, "stage2": self.stage2_label}[output]


#: The variants by name: the method first, then the removal table's baselines (a) to (d), each one
#: change from the method or from another baseline: (a) no field, 2D inpainting of each photo;
#: (b) the skip render alone (no reprojection, no painting); (c) NeRaser's ablation without plane
#: estimation (principal-axes box, reprojection unbounded, what no photo saw painted per frame);
#: (d) the method with only its box changed (principal axes instead of standing on the plane);
#: (e) the method with what no photo saw outside the never-seen areas painted in each frame
#: instead of painted once and carried by depth.
VARIANTS: dict[str, EraseVariant] = {
    v.name: v
    for v in (
        EraseVariant(METHOD, "nerase (erased frames)", "nerase (stage two)", field=True, renders_from="skip",
                     reproject=True, carry=True),
        EraseVariant("per_frame", "per-frame 2D inpainting (a)", "per-frame 2D inpainting (a), stage two"),
        EraseVariant("skip", "skip render, no inpainting (b)", "skip render, no inpainting (b), stage two",
                     field=True),
        EraseVariant("unrectified", "no plane estimation (c)", "no plane estimation (c), stage two", field=True,
                     reproject=True, plane=False, box="principal"),
        EraseVariant("pca_box", "box on principal axes (d)", "box on principal axes (d), stage two", field=True,
                     reproject=True, carry=True, box="principal"),
        EraseVariant("rest_per_frame", "rest painted per frame (e)", "rest painted per frame (e), stage two",
                     field=True, renders_from="skip", reproject=True, carry=True, rest="inpaint"),
    )
}
