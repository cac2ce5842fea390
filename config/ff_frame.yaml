# config/ff_plane.yaml's forward-facing sims with each never-seen area painted in its reference frame
# (nsa_paint: frame, the default), the same code; the upstream steps and the variants that paint
# no never-seen area, (a), (b) and (c), hard-linked from results_ff_plane; (d) and (e) left out
# (the method alone is set against its painting on the plane):
#   .venv/bin/snakemake --cores 2 --keep-going --rerun-triggers mtime --configfile config/removal_sims_ff.yaml config/ff_frame.yaml
results: results_ff_frame
removal:
  inpaint: {method: patch, rest: carry, nsa_paint: frame}
  baselines: [per_frame, skip, unrectified]
  stage2_baselines: [per_frame, skip, unrectified]
