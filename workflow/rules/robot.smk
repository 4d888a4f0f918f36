rule resolved_config:
    output:
        config=f"{OUT}/config.yaml",
    log:
        f"{OUT}/logs/resolved_config.log",
    benchmark:
        f"{OUT}/benchmarks/resolved_config.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=5,
    params:
        cfg=to_dict(CFG),
        code=code_hash("resolved_config.py"),
    script:
        "../scripts/resolved_config.py"


rule robot:
    output:
        urdf=f"{OUT}/robot/robot.urdf",
    log:
        f"{OUT}/logs/robot.log",
    benchmark:
        f"{OUT}/benchmarks/robot.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=5,
    params:
        robot=to_dict(CFG.robot),
        code=code_hash("robot.py"),
    script:
        "../scripts/robot.py"
