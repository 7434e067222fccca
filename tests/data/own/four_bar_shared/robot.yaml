# pm_pin's own four-bar with shared joint and link names (tests/data/own/generate.py):
# the revolute 'tool' is locked by joint_type FIXED.
closed_loop: [['coupler_tip', 'pin']]
type: ['6d']
name_mot: ['crank']
joint_name: ['tool']
joint_type: ['FIXED']
pm_pin:
  home:
    crank: 1.047197551197
    coupler: -0.418482423551
    rocker: 1.795774973396
    pin: -1.167059845751
