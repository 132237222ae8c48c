#!/usr/bin/env python3
"""Generates the multimodal trial set of `hri eval multimodal` (thesis 6.3; issue 7 "Evaluation").

Writes tests/data/multimodal/{speech,natural,deliberate}.json in format hri-multimodal-trials/1
(documented in tests/data/multimodal/README.md). Deterministic: the same --seed gives the same
bytes (random.Random(seed), sorted JSON keys, no clock). The committed files were made with

    python3 scripts/gen_multimodal_trials.py            # --seed 7 --out tests/data/multimodal

Sizes and mixes follow thesis 6.3: speech only 100 trials, natural 151 (140 object requests and
11 navigation commands), deliberate 148 (137 and 11). Five subjects (p1..p5); three of them
(p1, p2, p3) have their gaze tracked (look_at entries), as the thesis's three faceLAB volunteers.
Each scene is one room layout with one subject in it; layouts hold identical objects (a pair on
one surface, which a gesture or the side it stands on tells apart, and a pair split between two
surfaces, which a region word tells apart) and distinct ones, on tables, a chair and the floor.
"""

import argparse
import json
import os
import random

FORMAT = "hri-multimodal-trials/1"

# Subjects: pointing method and arm style they prefer, whether their gaze is tracked, height.
SUBJECTS = {
    "p1": {"method": "eye_hand", "arm": "outstretched", "gaze": True, "height_m": 1.78,
           "shirt": "blue", "skin": "light"},
    "p2": {"method": "forearm", "arm": "outstretched", "gaze": True, "height_m": 1.65,
           "shirt": "green", "skin": "medium"},
    "p3": {"method": "eye_hand", "arm": "bent", "gaze": True, "height_m": 1.72,
           "shirt": "purple", "skin": "light_medium"},
    "p4": {"method": "forearm", "arm": "bent", "gaze": False, "height_m": 1.84,
           "shirt": "grey", "skin": "medium_dark"},
    "p5": {"method": "eye_hand", "arm": "outstretched", "gaze": False, "height_m": 1.60,
           "shirt": "orange", "skin": "dark"},
}

# Surfaces: furniture id (as the objects' `place`, so "table"/"chair" name them), the height an
# object stands at, and the area objects are put in ([x0, x1], [y0, y1], room metres).
SURFACES = {
    "table1": {"z": 0.72, "x": (1.10, 1.50), "y": (0.55, 1.05), "word": "table"},
    "table2": {"z": 0.72, "x": (1.10, 1.50), "y": (-1.05, -0.55), "word": "table"},
    "chair1": {"z": 0.45, "x": (1.55, 1.75), "y": (-0.12, 0.12), "word": "chair"},
    "floor": {"z": 0.0, "x": (1.70, 2.10), "y": (-1.10, -0.50), "word": "floor"},
}
FURNITURE = [
    {"id": "table1", "kind": "table", "position": [1.3, 0.8], "size": [0.8, 0.6, 0.72],
     "colour": "light_wood"},
    {"id": "table2", "kind": "table", "position": [1.3, -0.8], "size": [0.8, 0.6, 0.72],
     "colour": "light_wood"},
    {"id": "chair1", "kind": "chair", "position": [1.65, 0.0], "size": [0.45, 0.45, 0.9],
     "colour": "wood"},
]
PLACES = {"kitchen": {"x": 3.8, "y": -2.0, "yaw_deg": 270},
          "door": {"x": 0.2, "y": 2.2, "yaw_deg": 90},
          "bedroom": {"x": 3.8, "y": 2.2, "yaw_deg": 90}}

TYPES = {"cup": ["red", "blue", "white"], "bowl": ["red", "green", "blue"],
         "plate": ["white", "yellow"], "box": ["orange", "brown"], "bottle": ["green", "blue"],
         "mug": ["black", "yellow"], "ball": ["yellow", "red"], "book": ["blue", "red"],
         "can": ["red", "green"]}


def pick_spot(rng, surface, taken):
    s = SURFACES[surface]
    for _ in range(200):
        x = round(rng.uniform(*s["x"]), 2)
        y = round(rng.uniform(*s["y"]), 2)
        if all((x - a) ** 2 + (y - b) ** 2 >= 0.18 ** 2 for a, b in taken):
            taken.append((x, y))
            return [x, y, s["z"]]
    raise RuntimeError("no room on " + surface)


def make_layout(rng, index):
    """One room layout: two identical pairs and five distinct objects."""
    types = list(TYPES)
    rng.shuffle(types)
    taken = {k: [] for k in SURFACES}
    objects = []
    counts = {}

    def add(typ, colour, surface):
        counts[typ] = counts.get(typ, 0) + 1
        oid = "%s%d" % (typ, counts[typ])
        pos = pick_spot(rng, surface, taken[surface])
        o = {"id": oid, "type": typ, "colour": colour, "position": pos}
        if surface != "floor":
            o["place"] = surface
        objects.append(o)
        return oid

    same_type = types[0]  # a pair on one table: only a gesture tells them apart
    split_type = types[1]  # a pair on a table and on the floor or chair: a region word helps
    same_colour = rng.choice(TYPES[same_type])
    split_colour = rng.choice(TYPES[split_type])
    table = rng.choice(["table1", "table2"])
    add(same_type, same_colour, table)
    add(same_type, same_colour, table)
    add(split_type, split_colour, rng.choice(["table1", "table2"]))
    add(split_type, split_colour, rng.choice(["floor", "chair1"]))
    # Same type as a pair but another colour (colour tells it apart), then unique types.
    others = [c for c in TYPES[same_type] if c != same_colour]
    add(same_type, others[0], "table2" if table == "table1" else "table1")
    surfaces = ["table1", "table2", "floor", "table1", "table2"]
    rng.shuffle(surfaces)
    for typ, surface in zip(types[2:6], surfaces):
        add(typ, rng.choice(TYPES[typ]), surface)
    return {"id": "L%d" % index, "objects": objects}


def scene_of(layout, subject):
    s = SUBJECTS[subject]
    return {
        "camera": {"x": 0.0, "y": 0.0, "height_m": 1.1, "yaw_deg": 0, "tilt_deg": 8},
        "room": {"furniture": FURNITURE},
        "objects": layout["objects"],
        "places": PLACES,
        "people": [{"id": subject, "height_m": s["height_m"], "shirt": s["shirt"],
                    "skin": s["skin"], "trousers": "navy",
                    "start": {"x": PERSON_AT[0], "y": PERSON_AT[1], "facing_deg": 180}}],
    }


def surface_of(o):
    return o.get("place", "floor")


def region_word(o):
    return SURFACES[surface_of(o)]["word"]


def twins(layout, o):
    return [p for p in layout["objects"]
            if p["id"] != o["id"] and p["type"] == o["type"] and p["colour"] == o["colour"]]


PERSON_AT = (2.6, 0.0)  # where every scene's person stands (scene_of)


def side_of(layout, o):
    """"left" or "right": where o is beside its twin on the same surface, as the person sees the
    pair (the bearing from the line of sight to the pair's centre; fusion/prs.h's side words);
    None when o has no twin on its surface."""
    same = [t for t in twins(layout, o) if surface_of(t) == surface_of(o)]
    if not same:
        return None
    group = [o] + same
    cx = sum(g["position"][0] for g in group) / len(group)
    cy = sum(g["position"][1] for g in group) / len(group)
    fx, fy = cx - PERSON_AT[0], cy - PERSON_AT[1]
    ox, oy = o["position"][0] - PERSON_AT[0], o["position"][1] - PERSON_AT[1]
    return "left" if fx * oy - fy * ox > 0 else "right"


def same_type(layout, o):
    return [p for p in layout["objects"] if p["id"] != o["id"] and p["type"] == o["type"]]


def describe(layout, o):
    """The dialogue's words for an object (fusion/dialogue.cpp describe_object)."""
    d = "the %s %s" % (o["colour"], o["type"])
    if twins(layout, o):
        digits = "".join(ch for ch in o["id"] if ch.isdigit())
        d += " number " + digits
    return d


def confirm_text(action, layout=None, obj=None, place=None, direction=None):
    if action == "bring":
        return "Do you want me to bring %s to you?" % describe(layout, obj)
    if action == "pick_up":
        return "Do you want me to pick up %s?" % describe(layout, obj)
    if action == "go_to":
        return "Do you want me to go to %s?" % ("that spot" if place is None else "the " + place)
    if action == "turn":
        return "Do you want me to turn %s?" % direction
    if action == "come":
        return "Do you want me to come to you?"
    raise ValueError(action)


def regex_quote(text):
    return "".join("\\" + ch if ch in ".?*+()[]{}|^$\\" else ch for ch in text)


class Script:
    def __init__(self):
        self.entries = []
        self.n = 0

    def new_id(self, stem):
        self.n += 1
        return "%s%d" % (stem, self.n)

    def add(self, e):
        self.entries.append(e)
        return e


def point(subject, target, hold, delay=0.0, ref=None, look=True):
    s = SUBJECTS[subject]
    e = {"action": "point_at", "target": target, "method": s["method"], "arm": s["arm"],
         "hand": "right", "duration_s": hold, "look": look}
    if ref:
        e["with"] = ref
    if delay:
        e["delay_s"] = delay
    return e


def answer_with_point(subject, target, hold, words, aid):
    g = point(subject, target, hold)
    g["id"] = aid + "_gesture"
    return [g, {"action": "say", "text": words, "id": aid, "with": g["id"], "delay_s": 0.5}]


def build_trial(rng, tid, condition, scene_id, layout, subject, request):
    """request: dict(kind, action, obj | place | spot | direction, words, gesture, look,
    clarify_which, clarify_missing)."""
    sc = Script()
    cmd = "cmd"
    start = round(rng.uniform(1.0, 2.0), 2)
    main = {"id": cmd, "action": "say", "text": request["words"]}
    hold = round(rng.uniform(1.2, 1.8), 1)
    if request.get("gesture") == "point":
        # People raise the arm as they begin to speak (the gesture leads the words, 6.2.3).
        g = point(subject, request["point_target"], hold)
        g.update(id="gesture", t=start)
        sc.add(g)
        main.update({"with": "gesture", "delay_s": round(rng.uniform(0.3, 0.9), 1)})
        sc.add(main)
    else:
        main["t"] = start
        sc.add(main)
    if request.get("gesture") == "posture":
        sc.add({"with": cmd, "action": "hold_posture", "posture": request["posture"],
                "duration_s": 1.5})
    if request.get("look"):
        sc.add({"with": cmd, "action": "look_at", "target": request["look"],
                "duration_s": round(rng.uniform(1.5, 2.5), 1),
                "delay_s": round(rng.uniform(0.0, 0.3), 1)})
    expect = {"action": request["action"]}
    if request["kind"] == "object":
        o = request["obj"]
        expect["targets"] = [{"kind": "object", "id": o["id"]}]
        text = confirm_text(request["action"], layout, o)
    elif "place" in request:
        expect["targets"] = [{"kind": "place", "id": request["place"]}]
        text = confirm_text("go_to", place=request["place"])
    elif "spot" in request:
        x, y = request["spot"]
        expect["spot"] = {"x": x, "y": y, "tolerance_m": 0.75}
        text = confirm_text("go_to")
    elif request["action"] == "turn":
        expect["targets"] = [{"kind": "direction", "id": request["direction"]}]
        text = confirm_text("turn", direction=request["direction"])
    else:
        expect["targets"] = []
        text = confirm_text(request["action"])
    q = regex_quote(text)
    timeout = 40
    # The confirmation of what the person meant is answered yes; any other confirmation no.
    sc.add({"id": "yes", "with": cmd, "on": {"robot_say_matches": "^" + q},
            "do": [{"action": "say", "text": "yes"}], "timeout_s": timeout})
    rest = regex_quote(text[len("Do you want me to "):])
    sc.add({"id": "no", "with": cmd, "on": {"robot_say_matches": "^Do you want me to (?!" + rest + ")"},
            "do": [{"action": "say", "text": "no"}], "timeout_s": timeout})
    # After a no the robot asks what to do: the person says the command again.
    again = [{"action": "say", "text": request["words"], "id": "again"}]
    if request.get("gesture") == "point":
        again = answer_with_point(subject, request["point_target"], hold, request["words"],
                                  "again")
    # The same when the robot asks for the action ("What do you want me to do with the cup?"),
    # once more if it asks again.
    sc.add({"id": "redo", "with": cmd, "on": {"robot_say_matches": "^What do you want me to do"},
            "do": again, "timeout_s": timeout})
    again2 = json.loads(json.dumps(again).replace('"again', '"again2'))
    sc.add({"id": "redo2", "after": "redo",
            "on": {"robot_say_matches": "^What do you want me to do"},
            "do": again2, "timeout_s": timeout})
    # Clarifying questions: which one / what object / where, answered as the person would.
    for k, (pattern, answer) in enumerate(request["clarify"]):
        aid = "ans%d" % k
        if answer.get("point"):
            do = answer_with_point(subject, answer["point"], hold, answer["words"], aid)
        else:
            do = [{"action": "say", "text": answer["words"], "id": aid}]
        e = {"id": "clarify%d" % k, "on": {"robot_say_matches": pattern}, "do": do,
             "timeout_s": timeout}
        # A wait answers once: a second wait with the same question is armed after the first.
        earlier = [j for j in range(k) if request["clarify"][j][0] == pattern]
        if earlier:
            e["after"] = "clarify%d" % earlier[-1]
        else:
            e["with"] = cmd
        sc.add(e)
    return {"id": tid, "scene": scene_id, "condition": condition, "kind": request["kind"],
            "subject": subject, "duration_s": 40, "script": sc.entries, "expect": expect}


def object_request(rng, condition, layout, subject, o):
    """What a subject says and does to ask for object o in a condition."""
    s = SUBJECTS[subject]
    action = rng.choices(["bring", "pick_up"], weights=[3, 1])[0]
    verb = {"bring": rng.choice(["bring me", "give me", "get me"]),
            "pick_up": rng.choice(["pick up", "take"])}[action]
    tw = twins(layout, o)
    st = same_type(layout, o)
    region = region_word(o)
    twin_same_surface = any(surface_of(t) == surface_of(o) or region_word(t) == region
                            for t in tw)
    req = {"kind": "object", "action": action, "obj": o, "clarify": []}
    if condition == "speech":
        # Long sentences with the properties spoken; the region when the person thinks it helps.
        pre = rng.choice(["", "", "could you please ", "robot please ", "please "])
        post = rng.choice(["", "", " please", " for me", " now"])
        colour = o["colour"] + " " if (st or rng.random() < 0.6) else ""
        where = ""
        if tw or (st and rng.random() < 0.5) or rng.random() < 0.3:
            where = " on the " + region
        # Identical objects on one surface: only where they stand tells them apart, so the
        # person says which side (6.3.1: "could only be distinguished by their spatial
        # locations"; 6.3.2.1: "that red ... cup at the right corner of the table").
        side = side_of(layout, o)
        if side:
            where = " on the %s of the %s" % (side, region)
        req["words"] = "%s%s the %s%s%s%s" % (pre, verb, colour, o["type"], where, post)
        # Asked which, the person can only say more about it.
        at = "on the %s of the %s" % (side, region) if side else "on the " + region
        req["clarify"] = [("^Which", {"words": "the %s one %s" % (o["colour"], at)}),
                          ("^What do you want me to (?!do)",
                           {"words": "the %s %s %s" % (o["colour"], o["type"], at)})]
        return req
    if condition == "natural":
        if not st and rng.random() < 0.75:
            # The type alone names it: speech only, short.
            req["words"] = "%s the %s" % (verb, o["type"])
        elif tw and twin_same_surface or rng.random() < 0.85:
            req["words"] = "%s that %s" % (verb, o["type"] if tw or rng.random() < 0.7
                                          else o["colour"] + " " + o["type"])
            req["gesture"] = "point"
            req["point_target"] = o["id"]
        else:
            # Noticed only this one: speech with the colour, looking at it (6.3.2.2).
            req["words"] = "%s the %s %s" % (verb, o["colour"], o["type"])
        if s["gaze"] and (req.get("gesture") or rng.random() < 0.5):
            req["look"] = o["id"]
        req["clarify"] = [("^Which", {"words": "that one", "point": o["id"]}),
                          ("^What do you want me to (?!do)",
                           {"words": "that %s" % o["type"], "point": o["id"]}),
                          ("^Which", {"words": "that one", "point": o["id"]})]
        return req
    # deliberate: redundant speech and gesture.
    where = " on the " + region if rng.random() < 0.7 else ""
    req["words"] = "%s that %s %s%s" % (verb, o["colour"], o["type"], where)
    if rng.random() < 0.95:
        req["gesture"] = "point"
        req["point_target"] = o["id"]
    if s["gaze"]:
        req["look"] = o["id"]
    req["clarify"] = [("^Which", {"words": "that %s one" % o["colour"], "point": o["id"]}),
                      ("^What do you want me to (?!do)",
                       {"words": "that %s %s" % (o["colour"], o["type"]), "point": o["id"]}),
                      ("^Which", {"words": "that one", "point": o["id"]})]
    return req


def navigation_request(rng, condition, subject, which):
    req = {"kind": "navigation", "clarify": []}
    if which == "turn":
        d = rng.choice(["left", "right"])
        req.update(action="turn", direction=d,
                   words=rng.choice(["turn %s", "turn to the %s", "please turn %s"]) % d)
        if condition == "deliberate" and rng.random() < 0.7:
            req["gesture"] = "posture"
            req["posture"] = "turn_" + d
        req["clarify"] = [("^What do you want me to (?!do)", {"words": "turn %s" % d})]
    elif which == "place":
        p = rng.choice(sorted(PLACES))
        req.update(action="go_to", place=p,
                   words=rng.choice(["go to the %s", "please go to the %s"]) % p)
        if condition == "deliberate":
            req["gesture"] = "point"
            req["point_target"] = p
        req["clarify"] = [("^What do you want me to (?!do)", {"words": "the %s" % p})]
    elif which == "spot":
        x = round(rng.uniform(0.6, 1.4), 2)
        y = round(rng.choice([-1, 1]) * rng.uniform(0.0, 0.4), 2)
        spot = {"x": x, "y": y}
        req.update(action="go_to", spot=(x, y), words=rng.choice(["go there", "go over there"]),
                   gesture="point", point_target=spot)
        req["clarify"] = [("^(Which|What do you want me to (?!do))",
                           {"words": "there", "point": spot})]
    else:  # come
        req.update(action="come", words=rng.choice(["come here", "come to me"]))
        req["clarify"] = [("^What do you want me to (?!do)", {"words": "come here"})]
    if condition == "speech" and "gesture" in req:
        del req["gesture"]
    return req


def generate(seed):
    rng = random.Random(seed)
    layouts = [make_layout(rng, i + 1) for i in range(6)]
    subjects = sorted(SUBJECTS)
    plans = {
        # condition: (object trials, navigation kinds)
        "speech": (86, ["turn"] * 7 + ["place"] * 5 + ["come"] * 2),
        "natural": (140, ["turn"] * 6 + ["spot"] * 3 + ["place"] * 2),
        "deliberate": (137, ["turn"] * 4 + ["spot"] * 4 + ["place"] * 3),
    }
    files = {}
    for condition, (n_object, nav) in plans.items():
        scenes, trials = {}, []
        kinds = ["object"] * n_object + nav
        rng.shuffle(kinds)
        for i, kind in enumerate(kinds):
            subject = subjects[i % len(subjects)]
            layout = layouts[rng.randrange(len(layouts))]
            scene_id = "%s_%s" % (layout["id"], subject)
            scenes[scene_id] = scene_of(layout, subject)
            tid = "%s-%03d" % (condition, i + 1)
            if kind == "object":
                # Targets: identical objects half the time (thesis: "some identical objects").
                pool = layout["objects"]
                with_twin = [o for o in pool if twins(layout, o)]
                o = rng.choice(with_twin if rng.random() < 0.45 else pool)
                req = object_request(rng, condition, layout, subject, o)
            else:
                if condition == "speech" and kind == "spot":
                    kind = "place"
                req = navigation_request(rng, condition, subject, kind)
            trials.append(build_trial(rng, tid, condition, scene_id, layout, subject, req))
        files[condition] = {
            "format": FORMAT,
            "condition": condition,
            "description": "hri eval multimodal, condition '%s' (thesis 6.3); generated by "
                           "scripts/gen_multimodal_trials.py --seed %d" % (condition, seed),
            "scenes": dict(sorted(scenes.items())),
            "trials": trials,
        }
    return files


def dump(doc):
    """One scene or trial per line: small files whose diffs show which trial changed."""
    one = lambda v: json.dumps(v, sort_keys=True, separators=(", ", ": "))
    out = ["{"]
    for key in ["format", "condition", "description"]:
        out.append('  %s: %s,' % (json.dumps(key), one(doc[key])))
    out.append('  "scenes": {')
    items = list(doc["scenes"].items())
    for i, (k, v) in enumerate(items):
        out.append("    %s: %s%s" % (json.dumps(k), one(v), "," if i + 1 < len(items) else ""))
    out.append("  },")
    out.append('  "trials": [')
    for i, t in enumerate(doc["trials"]):
        out.append("    %s%s" % (one(t), "," if i + 1 < len(doc["trials"]) else ""))
    out.append("  ]")
    out.append("}")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "tests",
                                                  "data", "multimodal"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for condition, doc in generate(args.seed).items():
        path = os.path.join(args.out, condition + ".json")
        with open(path, "w") as f:
            f.write(dump(doc))
        n_obj = sum(1 for t in doc["trials"] if t["kind"] == "object")
        print("%s: %d trials (%d object, %d navigation), %d scenes" %
              (path, len(doc["trials"]), n_obj, len(doc["trials"]) - n_obj, len(doc["scenes"])))


if __name__ == "__main__":
    main()
