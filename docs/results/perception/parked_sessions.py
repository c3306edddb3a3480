"""The parked protocols per recording session, for the reference model and the earlier 2.5 mm one.

    source env.sh && python docs/results/perception/parked_sessions.py [OLD_MODEL.npz]

Reads the parked bags of sessions 5300 and 5301 (`parked.yaml`, bags/perception/parked), of
session 6300 (`parked.yaml` with `seed: 6` and `sessions: 1`, bags/perception/parked_fresh) and
of sessions 7300 and 7301 (`seed: 7`, bags/perception/parked_fresh2), runs the parked centre
and boundary protocols of `whisker_perception.protocols` on each session alone (the code
`evaluate_protocols --parked` runs) at 0.5 / 10 whisks and 0.8 / 20 whisks, and writes
`parked_sessions.json` beside this file. OLD_MODEL: a model of 2.5 mm classes trained as the
reference model (`train_tracking ... --position-bin 0.0025`), for the comparison rows.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from whisker_perception import protocols, training
from whisker_perception.histogram_model import HistogramModel
from whisker_perception.stopping import StoppingRule

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent
SESSIONS = {
    5300: ('bags/perception/parked/bags', '*_s0_*'),
    5301: ('bags/perception/parked/bags', '*_s1_*'),
    6300: ('bags/perception/parked_fresh/bags', '*'),
    7300: ('bags/perception/parked_fresh2/bags', '*_s0_*'),
    7301: ('bags/perception/parked_fresh2/bags', '*_s1_*'),
}
RULES = ((0.5, 10), (0.8, 20))


def main() -> None:
    models = [ROOT / 'src/whisker_perception/models/lepora2012_model.npz', *map(Path, sys.argv[1:])]
    rows = []
    for path in models:
        model = HistogramModel.load(path)
        for session, (folder, pattern) in SESSIONS.items():
            parked = sorted((ROOT / folder).glob(pattern))
            data = training.scored_test_whisks(model, [], parked=parked, progress=False)
            for threshold, deadline in RULES:
                rule = StoppingRule(threshold=threshold, deadline_whisks=deadline)
                res = protocols.run_protocols(data, rule, seed=0, protocols=['parked_centre', 'parked_boundary'])
                centre, boundary = res['parked_centre'], res['parked_boundary']
                rows.append(
                    {
                        'model': str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path),
                        'classes': model.n_classes,
                        'session': session,
                        'bags': len(parked),
                        'threshold': threshold,
                        'deadline_whisks': deadline,
                        **{f'centre_{k}': centre[k] for k in ('decided', 'shape_accuracy', 'shape_error_mm')},
                        **{f'boundary_{k}': boundary[k] for k in ('decided', 'shape_accuracy', 'shape_error_mm')},
                        'centre_calibration_gap': centre['reliability']['mce_populated'],
                        'boundary_calibration_gap': boundary['reliability']['mce_populated'],
                        'ratio': boundary['shape_error_mm'] / centre['shape_error_mm'],
                    }
                )
                print(json.dumps(rows[-1]), flush=True)
    (HERE / 'parked_sessions.json').write_text(json.dumps(rows, indent=1))


if __name__ == '__main__':
    main()
