rule resolved_config:
    output:
        config=f"{OUT}/config.yaml",
    params:
        cfg=to_dict(CFG),
    log:
        f"{OUT}/logs/resolved_config.log",
    script:
        "../scripts/resolved_config.py"


rule robot:
    output:
        urdf=f"{OUT}/robot/robot.urdf",
    params:
        robot=to_dict(CFG.robot),
    log:
        f"{OUT}/logs/robot.log",
    script:
        "../scripts/robot.py"
