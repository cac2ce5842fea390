# The 360-degree sims whose objects cast shadows (phone_box, phone_shadow) with the removed objects'
# cast shadows lifted from the photos before any variant erases (removal.shadows, on by default since
# it was added) and the fill of config/sims_fill.yaml, every variant's stage two at 500 steps:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_shadow.yaml
# The runs of results_sims_fill are the same without it (made before the shadows step existed).
results: results_sims_shadow
