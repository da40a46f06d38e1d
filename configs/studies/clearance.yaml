# A parameter sweep of mission studies (safeland eval sweep, docs/mission-evaluation.md): the paper
# rule's clearance margin against safety and time to land, on the same seeds.
#
#   safeland eval sweep configs/studies/clearance.yaml --out sweep_clearance
#
# Every combination of `grid` is one study, flown by `safeland eval-mission` into
# <out>/point-<i>.csv; the report is <out>/sweep.{csv,md,html}.
pipelines: [../paper.yaml]           # relative to this file
seeds: 1-20
args: [--render-scale, "0.5", --fps, "10"]   # further eval-mission arguments of every point
grid:
  mission.clearance_s: [5, 10, 20, 30]
