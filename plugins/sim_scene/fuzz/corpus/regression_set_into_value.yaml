# regression: a set path that walks into a list entry holding a plain value (threw from yaml-cpp)
#set objects=[1, 2];objects.0.x=1
