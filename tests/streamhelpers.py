"""What the streamed-edit tests share: a walker edit with three handles and two keyframes."""

SPEC = {"version": 1,
        "handles": {"head": {"group": "head"}, "fl": {"group": "foot_fl"}, "hr": {"group": "foot_hr"}},
        "keyframes": [{"frame": 6, "handles": {"head": {"translate": [0, 0.3, 0.1]}}},
                      {"frame": 25, "influence": [18, 33],
                       "handles": {"head": {"translate": [0.1, -0.2, 0]}, "fl": {"translate": [0, 0.05, 0]}}}]}


def small_walker():
    import meshseq

    return meshseq.datasets.load("walker", frames=36, resolution=0.5)
