rule robot:
    output:
        urdf=f"{OUT}/robot/robot.urdf",
    params:
        robot=to_dict(CFG.robot),
    log:
        f"{OUT}/logs/robot.log",
    script:
        "../scripts/robot.py"
