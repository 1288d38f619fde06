# make paper: the 2019 comparison rerun on the simulator. Each run is an experiment file of its
# own (paper/), run by the session command one after the other; the campaign then sets the
# results beside the paper's (Table II settling times, the learned stiffnesses, Fig 5e's order)
# in <output>/paper-<date>-<time>/paper.md with the plots.
format: 1
name: paper
runs:
  - paper/dragon.yaml
  - paper/smooth.yaml
  - paper/stack.yaml
compare: paper_2019
