# gpal with the authors' scripts' choices, on the noiseless parabola: the claims the seed
# paper's scripts reproduce and gpal does not are re-checked on these trials
# (docs/reference.md "Traced differences: the seed paper"). The scripts' spiral keeps its
# rings 1 cell apart (spiral_thinned, docs/algorithm.md D23); their GPAL local scores a
# 3 sqrt(3) dx disk, visited cells included (gpal_disk, D7); they fit the GP afresh at
# every sample (fit mode paper, docs/fit_modes.md) in single precision (precision
# float32, D24): gpal's local with the fit alone (gpal 3) and with the disk too
# (gpal_disk 3). Merged over workflow/config.yaml; target `reference` builds it.
# Run with: snakemake -j2 --configfile workflow/config_scripts_choices.yaml (results in results/scripts_choices/)
results_dir: results/scripts_choices
surfaces: [parabola]
strategies:
  spiral: {seeds: 0}
  boustrophedon: {seeds: 0}
  gpal: {horizons: ["3"], seeds: 6, fit: {mode: paper, precision: float32}}
  gpal_disk: {seeds: 6, fit: {mode: paper, precision: float32}}
  spiral_thinned: {horizons: ["2"], seeds: 2}
