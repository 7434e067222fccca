# Closures of kossel_delta.urdf (machines/generate.py): arms 2 and 3 welded to the
# effector at their universal joints; arm 1 carries the effector in the tree.
closed_loop: [['arm2_tip', 'effector_joint2'], ['arm3_tip', 'effector_joint3']]
type: ['6d', '6d']
name_mot: ['carriage1', 'carriage2', 'carriage3']
