"""The nerase app (NeRaser's front door, seed 000 section 4.1): pick a capture, click the object,
check every frame's mask, run the removal, watch its progress and see the scene without the
object. A local web server (:mod:`nerase.app.server`) over the workflow's files
(:mod:`nerase.app.state`) that starts the pipeline's own Snakemake runs (:mod:`nerase.app.runner`)."""
