"""Collection markers: one JSON line per event on /collector/marker, which the dataset reads.

The collector records them between the observations of a collection bag (`reference`
frames of the empty membranes, each `sequence` with its tool, every `observation` and
`action`, a `discard`, `done`); the dataset builder pairs observations by them. They are
part of the bag format, so anything that writes a collection bag (the collector, the
simulated cell's sample bags) writes them with `marker`.
"""

import json

MARKER_EVENTS = ('reference', 'sequence', 'observation', 'action', 'discard', 'done')


def marker(event, **fields):
    """Return the JSON text of a collection marker."""
    if event not in MARKER_EVENTS:
        raise ValueError(f'unknown marker event {event!r}')
    return json.dumps({'event': event, **fields}, sort_keys=True)


def parse_marker(text):
    """Return the dict of a marker's JSON text; ValueError if it is not one."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f'collection marker is not JSON: {err}') from None
    if not isinstance(data, dict) or data.get('event') not in MARKER_EVENTS:
        raise ValueError(f'not a collection marker: {text[:80]!r}')
    return data
