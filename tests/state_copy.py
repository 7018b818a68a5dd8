"""State dicts as a checkpoint gives them back."""

import json

from bps.run.encoding import decode, encode


def through_checkpoint(state):
    """`state` encoded as a checkpoint stores it (JSON text and .npy bytes) and decoded again:
    equal values, no object shared with the original."""
    tree, arrays = encode(state)
    return decode(json.loads(json.dumps(tree)), arrays.__getitem__)
