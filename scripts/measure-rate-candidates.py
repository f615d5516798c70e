import json, math, random, sys
# Random 4-contact grasps: contacts uniform on a sphere of radius 5 cm, each normal the
# inward radius tilted by up to 30 degrees, friction 0.5; the load a weight of 0.1-1 kg
# at a point up to 1 cm from the centre.
n = int(sys.argv[1]); seed = int(sys.argv[2]); out = sys.argv[3]
rng = random.Random(seed)
def unit():
    while True:
        v = [rng.gauss(0, 1) for _ in range(3)]
        s = math.sqrt(sum(x * x for x in v))
        if s > 1e-6:
            return [x / s for x in v]
cands = []
for _ in range(n):
    contacts = []
    for _ in range(4):
        p = unit()
        tilt = math.radians(30) * rng.random()
        while True:
            a = unit()
            d = sum(x * y for x, y in zip(a, p))
            perp = [x - d * y for x, y in zip(a, p)]
            s = math.sqrt(sum(x * x for x in perp))
            if s > 1e-3:
                perp = [x / s for x in perp]
                break
        normal = [-math.cos(tilt) * x + math.sin(tilt) * y for x, y in zip(p, perp)]
        contacts.append({"position": [0.05 * x for x in p], "normal": normal, "friction": 0.5})
    mass = 0.1 + 0.9 * rng.random()
    point = [0.01 * x * rng.random() for x in unit()]
    cands.append({"contacts": contacts, "load": {"force": [0, 0, -9.81 * mass], "point": point}})
json.dump({"candidates": cands}, open(out, "w"))
