# DGM Vaihingen rural tile labels (single-channel ids; ../shared/data/aerial_labelled/README.md).
encoding: id
classes:
  - {value: 0, name: road, role: road}
  - {value: 1, name: traffic island, role: landable}
  - {value: 2, name: grass, role: landable}
  - {value: 3, name: agriculture, role: landable}
  - {value: 4, name: tree, role: obstacle}
  - {value: 5, name: car, role: moving}
