"""Coefficients of the slope calibration (generated; do not edit by hand).

Fitted on 335 decisions of gen:7000:200, kitti-level-dev, slope-dev
(held out: 0003 b 9000 15000; l2 0.3; source weights gen=0.25) by
python -m bendpath_ros.evaluation.slope_calibration --fit.
"""

TABLE = {
    'intercept': 1.724884,
    'weights': {
        'source=outline profile': 1.006104,
        'source=outline crest': 0.772454,
        'source=horizontal (weak outline)': -0.582924,
        'source=board width far': 1.348391,
        'source=board width crest': -0.637232,
        'source=fence posts': 0.086462,
        'source=fence posts level': 0.024853,
        'source=skyline crest': 0.343528,
        'source=skyline rise': 0.802981,
        'source=skyline level': -0.814321,
        'source=vanishing points': -2.350295,
        'level': 1.113982,
        'margin': 0.100946,
        'near_dead_band': -1.700206,
        'steep': -0.965422,
        'log_support': -0.829579,
        'gain': 0.628205,
        'sigma': 0.101421,
        'far_rows': 1.155178,
        'vp_confidence': -1.012199,
        'agree': 0.368039,
        'disagree': 0.089283,
    },
}
