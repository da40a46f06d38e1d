seed: 11
random: enrg{eate II (5, 10.2 and
# 16 km/h). +s: [1, 3], trees: [2, 5], people: [1, 3], cars: [0, 2]}
