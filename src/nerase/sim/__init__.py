"""A deterministic scene simulator with exact ground truth for object removal.

It renders a capture of a procedural scene (objects on a textured support plane, a room or dome
around them) along a hand-held orbit: RGB, metric depth, object masks, the same frames without each
object, and exact geometry (support plane, object boxes, never-seen areas). Modules, one idea each:

- :mod:`~nerase.sim.spec`      YAML spec -> validated dict with defaults (``load_spec``)
- :mod:`~nerase.sim.geometry`  float64 ray / primitive intersection (open3d for meshes)
- :mod:`~nerase.sim.textures`  checker and value-noise textures
- :mod:`~nerase.sim.scene`     the scene of a spec (``SimScene``): surfaces, materials, support frame, object boxes
- :mod:`~nerase.sim.camera`    intrinsics, lens distortion, the orbit path
- :mod:`~nerase.sim.shading`   Lambert + ambient, Blinn-Phong, shadow rays
- :mod:`~nerase.sim.effects`   depth noise, pose noise, exposure drift, shutter sampling
- :mod:`~nerase.sim.frame`     one frame with its per-object removal ground truth
- :mod:`~nerase.sim.nsa`       true never-seen area per object (``true_never_seen_area``)
- :mod:`~nerase.sim.render`    ``simulate``: all frames -> capture/ and gt/ folders

Import what you need from those modules (``from nerase.sim.render import simulate``,
``from nerase.sim.spec import load_spec``); this package module imports none of them, so reading
a spec does not load open3d. Run ``python -m nerase.sim SPEC.yaml OUTDIR``.
"""
