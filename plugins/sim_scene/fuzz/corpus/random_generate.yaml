seed: 12
random: {generate: true, extent_m: 30, buildings: [1, 3], trees: [2, 5], people: [1, 3], cars: [0, 2]}
