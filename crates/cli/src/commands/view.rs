//! `prt view`: the interactive viewer (`prt_viewer`) on a demo scene, a glTF scene or a
//! mesh on a ground, lit by an environment map; with `--screenshot F.png --frames K` it
//! renders `K` frames headless-style (fixed window size, frame `k` at time
//! `k · prt_viewer::HEADLESS_DT`), writes the last one and exits.
//!
//! Scene building reuses `prt shexp`'s demo scenes and embedded assets
//! (`super::shexp::build_scene`, `super::shexp::asset`) and the demo's blockers
//! (`prt_viewer::ViewerScene::with_demo_blockers` over `prt_shexp::demo`).

use anyhow::{Context, bail};
use prt_scene::{AnimatedScene, Material, Motion, SceneObject};
use std::path::{Path, PathBuf};

use super::common;
use super::shexp::{SceneName, asset, build_scene};

/// Arguments of `prt view`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Opens the interactive SHEXP viewer: the scene's meshes shaded by SHEXP soft \
shadows from the environment map (also its background, tone-mapped). Drag to orbit, scroll to zoom; \
the panel switches the method and band count, rotates the environment, plays, pauses and scrubs the \
animation, toggles the sphere-set overlay, self-visibility and hierarchical culling, and shows frame \
time, FPS and blockers per receiver. Shading runs on the GPU through prt-gpu where the options have \
a GPU path, else on the CPU (prt_shexp); the panel says which. With --biscale it shows bi-scale \
radiance transfer instead (prt biscale's deforming receivers and BTF materials, per pixel on the CPU), \
with a material switch, the lobe count, macro shadows on/off and the shading path. With --screenshot \
it renders --frames frames in a fixed-size window, writes the last one and exits."
)]
pub struct Args {
    /// Scene: `moving-objects`, `bending`, `mvc-deform` (built-in demos), or a glTF file
    /// (`.gltf` / `.glb`, its animation and skins).
    #[arg(long, default_value = "moving-objects")]
    pub scene: String,
    /// A mesh (OBJ, PLY, OFF, glTF) shown still on a ground plane, instead of --scene.
    #[arg(long, conflicts_with = "scene")]
    pub mesh: Option<PathBuf>,
    /// Environment map (lat-long EXR or HDR); default: the built-in `studio_512x256.exr`.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// Spheres fitted to each moving object (variational; octree if that fails).
    #[arg(long, default_value_t = 32, value_parser = common::in_range(1usize, 4096))]
    pub spheres: usize,
    /// Diffuse albedo of every surface.
    #[arg(long, default_value_t = 0.7, value_parser = common::in_range(0.0f32, 1.0))]
    pub albedo: f32,
    /// Initial shading method (`prt shexp --help` lists them).
    #[arg(long, default_value = "hyb")]
    pub method: String,
    /// Initial SH band count.
    #[arg(long, default_value_t = 4, value_parser = common::in_range(2usize, prt_sh::MAX_BANDS))]
    pub bands: usize,
    /// Initial environment rotation about +Y, degrees.
    #[arg(long, default_value_t = 0.0, value_parser = common::finite, allow_hyphen_values = true)]
    pub env_rotation: f32,
    /// Write a PNG of the window after --frames frames and exit (fixed --width × --height).
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// With --screenshot: also write the CPU rasterizer's render of the same frame's 3D
    /// viewport (same camera, same per-vertex shading) as a PNG, for comparisons.
    #[arg(long, requires = "screenshot")]
    pub reference: Option<PathBuf>,
    /// Frames rendered before the screenshot (frame k shows t = k/30 s).
    #[arg(long, default_value_t = 5, value_parser = common::in_range(1usize, 100_000))]
    pub frames: usize,
    /// Window width in points.
    #[arg(long, default_value_t = 800, value_parser = common::in_range(400u32, 8192))]
    pub width: u32,
    /// Window height in points.
    #[arg(long, default_value_t = 600, value_parser = common::in_range(300u32, 8192))]
    pub height: u32,
    /// Bi-scale mode (SHEXP + LDPRT, `prt biscale`): the deforming receiver `cloth`,
    /// `bending`, `armadillo` or a mesh file, with BTF materials rendered per pixel; the
    /// panel switches the material, the lobe count, macro shadows and the shading path.
    #[arg(long, conflicts_with_all = ["scene", "mesh"])]
    pub biscale: Option<String>,
    /// With --biscale: an RTT archive with lobes (`prt btf fit`); repeat for several
    /// materials (same band count). Default: the three built-in materials of `prt biscale`.
    #[arg(long, requires = "biscale")]
    pub rtt: Vec<PathBuf>,
}

/// Runs `prt view`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if prt_shexp::method_by_name(&args.method).is_none() {
        bail!("unknown --method {} (see prt shexp --help)", args.method);
    }
    for p in [&args.screenshot, &args.reference].into_iter().flatten() {
        if p.extension().and_then(|e| e.to_str()) != Some("png") {
            bail!("{}: the screenshot must be a .png file", p.display());
        }
    }
    let (env_path, env) = match &args.env {
        Some(p) => (
            p.clone(),
            common::load_environment(p, prt_io::Layout::Auto)?,
        ),
        None => {
            let (path, bytes) = asset("env/studio_512x256.exr")?;
            let (map, _) = prt_io::load_environment_from_bytes(&bytes, &path, &Default::default())
                .with_context(|| format!("loading {}", path.display()))?;
            common::check_environment(&map, &path)?;
            (path, map)
        }
    };
    if let Some(name) = &args.biscale {
        let state = biscale_state(args, name, env, &env_path)?;
        return show(args, state);
    }
    let light = common::project_sh(&env, prt_sh::MAX_BANDS, &env_path)?;
    let (scene, label) = load_scene(args)?;
    eprintln!(
        "prt view: {} ({} objects), fitting {} spheres per moving object",
        label,
        scene.objects.len(),
        args.spheres
    );
    let setup = prt_viewer::ViewerScene::with_demo_blockers(
        scene,
        env,
        light,
        args.spheres,
        args.albedo,
        format!("{label} · {}", env_path.display()),
    )?;
    let mut state = prt_viewer::ViewerState::new(setup, true)?;
    state.apply(prt_viewer::Action::Method(args.method.clone()));
    state.apply(prt_viewer::Action::Bands(args.bands));
    state.apply(prt_viewer::Action::EnvRotation(args.env_rotation));
    show(args, state)
}

/// The bi-scale view of `--biscale NAME`: the scene and materials of `prt biscale`.
fn biscale_state(
    args: &Args,
    name: &str,
    env: prt_scene::EnvironmentMap,
    env_path: &Path,
) -> anyhow::Result<prt_viewer::BiscaleState> {
    let (label, scene) = super::biscale::build_scene(name, args.spheres)?;
    let (materials, labels): (Vec<_>, Vec<_>) = if args.rtt.is_empty() {
        prt_biscale::pipeline::builtin_materials(4, 4, 3)
            .into_iter()
            .map(|e| (e.material, e.label))
            .unzip()
    } else {
        let mut v = Vec::new();
        for p in &args.rtt {
            v.push((
                super::biscale::load_material(p, None)?.0,
                p.display().to_string(),
            ));
        }
        v.into_iter().unzip()
    };
    eprintln!("prt view: bi-scale {label}, {} materials", materials.len());
    let pipeline = prt_biscale::pipeline::Pipeline::new(scene, materials, env)
        .with_context(|| format!("bi-scale lighting from {}", env_path.display()))?;
    Ok(prt_viewer::BiscaleState::new(
        prt_viewer::BiscaleView {
            pipeline,
            material_labels: labels,
            label: format!("{label} · {}", env_path.display()),
        },
        true,
    )?)
}

/// Opens the window on `content`; with --screenshot writes the capture (and --reference).
fn show(args: &Args, content: impl Into<prt_viewer::ViewerContent>) -> anyhow::Result<()> {
    let options = prt_viewer::RunOptions {
        window_size: [args.width as f32, args.height as f32],
        screenshot_frames: args.screenshot.as_ref().map(|_| args.frames),
        reference: args.reference.is_some(),
        playing: true,
    };
    let shot = prt_viewer::run(content, &options)?;
    if let (Some(path), Some(shot)) = (&args.screenshot, shot) {
        let rgb: Vec<u8> = shot
            .rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        write_png(path, &rgb, shot.width, shot.height)?;
        let [x, y, w, h] = shot.viewport;
        println!(
            "screenshot: {} ({}×{})",
            path.display(),
            shot.width,
            shot.height
        );
        println!("viewport: {x} {y} {w} {h}");
        println!("time: {:.6}", shot.time);
        if let (Some(p), Some(r)) = (&args.reference, &shot.reference_rgb) {
            write_png(p, r, w, h)?;
            println!("reference: {}", p.display());
        }
    }
    Ok(())
}

fn write_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> anyhow::Result<()> {
    let bytes = prt_viewer::encode_png_rgb8(rgb, width, height)
        .with_context(|| format!("encoding {}", path.display()))?;
    prt_io::write_atomically(path, |w| {
        std::io::Write::write_all(w, &bytes).map_err(|source| prt_io::IoError::Io {
            path: path.to_path_buf(),
            source,
        })
    })?;
    Ok(())
}

/// The scene of `--mesh` or `--scene`, and its label.
fn load_scene(args: &Args) -> anyhow::Result<(AnimatedScene, String)> {
    if let Some(path) = &args.mesh {
        let mesh = common::load_mesh(path)?;
        let name = path
            .file_stem()
            .map_or("mesh".into(), |s| s.to_string_lossy().into_owned());
        let mut scene = AnimatedScene {
            name: name.clone(),
            objects: vec![SceneObject {
                name: name.clone(),
                mesh: prt_deform::scenes::normalize_on_ground(&mesh, 1.0),
                material: Material::default(),
                motion: Motion::Static,
            }],
            period: 0.0,
            textures: Vec::new(),
        };
        // A still mesh is static like the ground: add it as the only object, then a ground.
        scene.objects[0].motion = Motion::Static;
        let ground = prt_scene::ground_grid(glam::Vec3::ZERO, 1.5, 96);
        scene.objects.push(SceneObject {
            name: "ground".into(),
            mesh: ground,
            material: Material::default(),
            motion: Motion::Static,
        });
        return Ok((scene, path.display().to_string()));
    }
    let named = match args.scene.as_str() {
        "moving-objects" => Some(SceneName::MovingObjects),
        "bending" => Some(SceneName::Bending),
        "mvc-deform" => Some(SceneName::MvcDeform),
        _ => None,
    };
    if let Some(n) = named {
        return Ok((build_scene(n)?, args.scene.clone()));
    }
    let path = Path::new(&args.scene);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("gltf" | "glb")) {
        bail!(
            "--scene {}: not a built-in scene (moving-objects, bending, mvc-deform) nor a .gltf / .glb file",
            args.scene
        );
    }
    let mut scene = prt_io::load_gltf_animated(path)?;
    prt_deform::scenes::add_ground(&mut scene, 96);
    Ok((scene, path.display().to_string()))
}
