# Closures of hexapod.urdf (machines/generate.py): legs 2..6 meet the platform at
# ball joints ('3d'); leg 1 carries the platform through its ball joint s1.
closed_loop: [['tip2', 'anchor2'], ['tip3', 'anchor3'], ['tip4', 'anchor4'], ['tip5', 'anchor5'], ['tip6', 'anchor6']]
type: ['3d', '3d', '3d', '3d', '3d']
name_mot: ['leg1', 'leg2', 'leg3', 'leg4', 'leg5', 'leg6']
joint_name: ['s1']
joint_type: ['SPHERICAL']
