# The 360-degree sims whose objects cast shadows (phone_box, phone_shadow) with the removed objects'
# cast shadows lifted from the photos before any variant erases (removal.shadows, on by default since
# it was added) and the fill of config/sims_fill.yaml, every variant's stage two at 500 steps (ran at
# commit 5d0d775, the first version of the step; config/sims_expo.yaml has the later code):
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_shadow.yaml
# The runs of results_sims_fill are the same without it (made before the shadows step existed).
results: results_sims_shadow
