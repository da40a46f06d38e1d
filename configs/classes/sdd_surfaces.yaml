# Stanford Drone Dataset surfaces (single-channel ids; ../shared/data/aerial_labelled/README.md).
# "greens" mixes lawn and trees.
encoding: id
classes:
  - {value: 0, name: unlabelled, role: ignore}
  - {value: 1, name: road, role: road}
  - {value: 2, name: sidewalk, role: landable}
  - {value: 3, name: greens, role: landable}
