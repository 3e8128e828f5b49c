//! One function per subcommand: its config, its pipeline, its run.

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use dtm_retarget::config::{Config, ConfigError, ConfigLoader};
use dtm_retarget::pipeline::{self, BuildError, ConfigWatcher, PipelineSpec};

use super::args::*;
use super::error::*;
use super::run::*;

pub(crate) fn load_config(
    args: &ConfigArgs,
    pipeline_overrides: Option<&toml::Table>,
) -> Result<Config> {
    Ok(config_layers(args, pipeline_overrides)?)
}

pub(crate) fn config_layers(
    args: &ConfigArgs,
    pipeline_overrides: Option<&toml::Table>,
) -> Result<Config, ConfigError> {
    let mut l = ConfigLoader::new();
    if let Some(t) = pipeline_overrides {
        l.add_table(t.clone(), "pipeline [config]");
    }
    for f in &args.configs {
        l.add_file(f)?;
    }
    for s in &args.sets {
        l.add_set(s)?;
    }
    if let Some([x, y]) = args.performer_at {
        l.add_set(&format!("silhouette.performer_at=[{x:?}, {y:?}]"))?;
    }
    l.build()
}

pub(crate) fn print_config(a: ConfigArgs) -> Result<(), Failure> {
    let cfg = load_config(&a, None).map_err(Failure::usage)?;
    print!(
        "{}",
        toml::to_string_pretty(&cfg)
            .context("cannot print the configuration")
            .map_err(Failure::usage)?
    );
    Ok(())
}

pub(crate) fn validate(a: ValidateArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.file)
        .with_context(|| format!("cannot read {}", a.file.display()))
        .map_err(Failure::usage)?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| {
            anyhow!("{} is not valid TOML: {}", a.file.display(), e.message())
        })
        .map_err(Failure::usage)?;
    if table.contains_key("source") || table.contains_key("sinks") || table.contains_key("stages") {
        let spec = PipelineSpec::from_toml(&text)
            .map_err(|m| anyhow!("{}: {m}", a.file.display()))
            .map_err(Failure::usage)?;
        let mut problems = spec.check();
        match config_layers(&ConfigArgs::default(), Some(&spec.config)) {
            Err(ConfigError::Invalid(v)) => problems.extend(v),
            Err(e) => return Err(e.into()),
            Ok(_) => {}
        }
        if !problems.is_empty() {
            return Err(BuildError::Invalid(problems).into());
        }
        println!("{}: a valid pipeline", a.file.display());
    } else {
        let mut l = ConfigLoader::new();
        l.add_str(&text, &a.file.display().to_string())?;
        l.build()?;
        println!("{}: a valid configuration", a.file.display());
    }
    Ok(())
}

pub(crate) fn run_file(a: RunArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.pipeline)
        .with_context(|| format!("cannot read {}", a.pipeline.display()))
        .map_err(Failure::usage)?;
    // `--set source.…`, `--set subject.…` and `--set name=…` address the pipeline; other
    // keys the config.
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| {
            anyhow!(
                "{} is not valid TOML: {}",
                a.pipeline.display(),
                e.message()
            )
        })
        .map_err(Failure::usage)?;
    let mut config_sets = Vec::new();
    for s in &a.config.sets {
        let key = s.split('=').next().unwrap_or("");
        if key.starts_with("source.") || key.starts_with("subject.") || key == "name" {
            let t = dtm_retarget::config::parse_assignment(s)?;
            merge(&mut table, t);
        } else {
            config_sets.push(s.clone());
        }
    }
    let spec: PipelineSpec = table
        .try_into()
        .map_err(|e: toml::de::Error| anyhow!("{}: {}", a.pipeline.display(), e.message().trim()))
        .map_err(Failure::usage)?;
    let cfg = load_config(
        &ConfigArgs {
            configs: a.config.configs.clone(),
            sets: config_sets.clone(),
            performer_at: a.config.performer_at,
        },
        Some(&spec.config),
    )
    .map_err(Failure::usage)?;
    let watcher = a.watch.watch_config.then(|| {
        ConfigWatcher::new(
            Some(spec.config.clone()),
            &a.config.configs,
            &config_sets,
            cfg.clone(),
        )
    });
    execute_with(&spec, &cfg, &a.run, watcher)
}

pub(crate) fn merge(dst: &mut toml::Table, src: toml::Table) {
    for (k, v) in src {
        match (dst.get_mut(&k), v) {
            (Some(toml::Value::Table(d)), toml::Value::Table(s)) => merge(d, s),
            (_, v) => {
                dst.insert(k, v);
            }
        }
    }
}

pub(crate) fn analyze(a: AnalyzeArgs) -> Result<(), Failure> {
    let cfg = load_config(&a.config, None).map_err(Failure::usage)?;
    let spec = pipeline::analyze_spec(
        &a.performer,
        a.performer_masks.as_deref(),
        a.overlay.as_deref(),
        a.dtm_log.as_deref(),
    );
    execute(&spec, &cfg, &a.run)
}

pub(crate) fn transcode(a: TranscodeArgs) -> Result<(), Failure> {
    let cfg = load_config(&a.config, None).map_err(Failure::usage)?;
    let subject = pipeline::SubjectSpec {
        image: a.subject.to_string_lossy().into_owned(),
        mask: a.subject_mask.map(|p| p.to_string_lossy().into_owned()),
        background: a.background.map(|p| p.to_string_lossy().into_owned()),
    };
    let outs = pipeline::TranscodeOutputs {
        output: a.output,
        subject_masks: a.subject_masks,
        performer_masks: a.performer_masks,
        overlay: a.overlay,
        dtm_log: a.dtm_log,
        side_by_side: a.side_by_side,
    };
    let spec = pipeline::transcode_spec(&a.performer, subject, &outs);
    execute(&spec, &cfg, &a.run)?;
    let video_out = !outs.output.to_ascii_lowercase().ends_with(".png");
    if !a.no_audio && video_out && !dtm_retarget::media::Pattern::looks_like(&a.performer) {
        copy_audio(Path::new(&a.performer), Path::new(&outs.output));
    }
    Ok(())
}

/// The performer's audio into the finished output (README: Audio); a failure leaves
/// the video-only output and a warning.
pub(crate) fn copy_audio(performer: &Path, output: &Path) {
    use dtm_retarget::media::{add_audio, AudioOutcome};
    match add_audio(performer, output) {
        Ok(AudioOutcome::NoAudio | AudioOutcome::Copied(_) | AudioOutcome::Encoded(_)) => {}
        Err(e) => log::warn!(
            "{}: its audio could not be copied ({}); {} has the video only",
            performer.display(),
            error_chain(&e),
            output.display()
        ),
        Ok(AudioOutcome::Unsupported(codec)) => log::warn!(
            "{}: its audio ({codec}) cannot be stored in {}, nor as AAC; the output has no audio (use .mkv, or --no-audio to silence this)",
            performer.display(),
            output.display()
        ),
    }
}

pub(crate) fn demo(a: DemoArgs) -> Result<(), Failure> {
    let cfg = load_config(&a.config, None).map_err(Failure::usage)?;
    let dir = &a.output_dir;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))
        .map_err(Failure::usage)?;
    let clip = dir.join("performer.mkv");
    let still = dir.join("subject.png");
    if !a.run.quiet {
        eprintln!(
            "rendering the built-in performer clip to {} and the subject still to {}",
            clip.display(),
            still.display()
        );
    }
    render_demo_inputs(&clip, &still).map_err(Failure::Runtime)?;
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();
    let outs = pipeline::TranscodeOutputs {
        output: path("result.mp4"),
        subject_masks: None,
        performer_masks: Some(path("performer-masks/%05d.png")),
        overlay: Some(path("overlay.mp4")),
        dtm_log: Some(path("dtm.jsonl")),
        side_by_side: Some(path("side-by-side.mp4")),
    };
    let subject = pipeline::SubjectSpec {
        image: path("subject.png"),
        mask: None,
        background: None,
    };
    let spec = pipeline::transcode_spec(&clip.to_string_lossy(), subject, &outs);
    execute(&spec, &cfg, &a.run)?;
    if !a.run.quiet {
        eprintln!(
            "wrote {}: result.mp4, side-by-side.mp4, overlay.mp4, dtm.jsonl, performer-masks/",
            dir.display()
        );
    }
    Ok(())
}

pub(crate) fn render_demo_inputs(path: &Path, still_path: &Path) -> Result<()> {
    use dtm_retarget::scene::{place_standing, subject_still, FigureSpec, Scene, SceneConfig};
    let spec = FigureSpec::subject();
    let pose = place_standing(&spec, 480, 540, 0.8);
    subject_still(&spec, &pose, 480, 540, 11)
        .save(still_path)
        .with_context(|| format!("cannot write {}", still_path.display()))?;
    let scene = Scene::new(SceneConfig::demo());
    pipeline::evaluate::render_clip(&scene, &path.to_string_lossy(), None)
        .map_err(|e| anyhow!(e))?;
    Ok(())
}

pub(crate) fn live(a: LiveArgs) -> Result<(), Failure> {
    if !a.window && a.virtual_camera.is_none() && a.output.is_none() {
        return Err(Failure::Usage(anyhow!(
            "live needs somewhere to show the result: give --window, --virtual-camera DEVICE and/or --output PATH"
        )));
    }
    let cfg = load_config(&a.config, None).map_err(Failure::usage)?;
    let subject = pipeline::SubjectSpec {
        image: a.subject.to_string_lossy().into_owned(),
        mask: a.subject_mask.map(|p| p.to_string_lossy().into_owned()),
        background: a.background.map(|p| p.to_string_lossy().into_owned()),
    };
    let spec = pipeline::live_spec(
        &a.device,
        a.realtime,
        a.looped,
        subject,
        &pipeline::LiveOutputs {
            window: a.window,
            virtual_camera: a.virtual_camera,
            output: a.output,
        },
    );
    let watcher = a
        .watch_config
        .then(|| ConfigWatcher::new(None, &a.config.configs, &a.config.sets, cfg.clone()));
    execute_with(&spec, &cfg, &a.run, watcher)
}

pub(crate) fn devices() -> Result<(), Failure> {
    let list = dtm_retarget::camera::v4l2::list_devices();
    if !cfg!(feature = "v4l2") {
        println!("this dtm-retarget was built without V4L2 (the `v4l2` feature): no devices");
        return Ok(());
    }
    if list.is_empty() {
        println!("no V4L2 devices found (/dev/video* is empty or unreadable)");
        return Ok(());
    }
    for d in list {
        let mut roles = Vec::new();
        if d.capture {
            roles.push("capture");
        }
        if d.output {
            roles.push("output (virtual camera)");
        }
        println!(
            "{}  {:?} ({})  {}",
            d.path.display(),
            d.name,
            d.driver,
            if roles.is_empty() {
                "neither capture nor output".to_string()
            } else {
                roles.join(", ")
            }
        );
        for f in &d.formats {
            let sizes: Vec<String> = f
                .sizes
                .iter()
                .map(|s| {
                    let fps: Vec<String> = s.fps.iter().map(|r| format!("{r:.0}")).collect();
                    if fps.is_empty() {
                        format!("{}×{}", s.width, s.height)
                    } else {
                        format!("{}×{} @ {} fps", s.width, s.height, fps.join("/"))
                    }
                })
                .collect();
            println!(
                "    {:<4}  {}: {}",
                f.fourcc,
                f.description,
                sizes.join("; ")
            );
        }
    }
    Ok(())
}
