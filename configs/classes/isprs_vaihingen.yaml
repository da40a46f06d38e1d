# ISPRS Vaihingen labels (single-channel ids; ../shared/data/aerial_labelled/README.md).
# Roles: landable, road, obstacle, moving, water, ignore. Free ground = landable or road.
encoding: id
classes:
  - {value: 0, name: boundary, role: ignore}
  - {value: 1, name: impervious surface, role: road}
  - {value: 2, name: building, role: obstacle}
  - {value: 3, name: low vegetation, role: landable}
  - {value: 4, name: tree, role: obstacle}
  - {value: 5, name: car, role: moving}
  - {value: 6, name: clutter, role: obstacle}
