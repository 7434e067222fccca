# Closure of five_bar.urdf (machines/generate.py): distal 2's tip is pinned to the
# effector on distal 1 (a point closure; its row along Z is redundant in the plane).
closed_loop: [['effector', 'tip2']]
type: ['3d']
name_mot: ['motor1', 'motor2']
