//! glTF 2.0 (JSON `.gltf` with external or data-URI buffers, or binary `.glb`) through
//! the `gltf` crate, into a [`prt_scene::SceneGraph`]: nodes, meshes (all triangle
//! primitives of a mesh merged, each primitive's range and material kept as a
//! [`prt_scene::MeshPart`]), skins, animations and materials
//! (`pbrMetallicRoughness.baseColorFactor` as albedo, `emissiveFactor` ×
//! `KHR_materials_emissive_strength` as emission); and into the one animated scene model,
//! [`prt_scene::AnimatedScene`] ([`load_gltf_animated`]), where a mesh whose primitives
//! have different materials becomes one object per run of primitives of one material, in
//! order (the vertices keep the file's order).
//!
//! Before any accessor is read, every buffer, view and used accessor is checked against
//! the bytes actually present and against the expected component types, so hostile
//! files give errors instead of reaching the reader's panics. Sparse accessors,
//! morph-target animation channels, and points/lines primitives are not read (the
//! first is rejected as unsupported, the others skipped).

use std::path::Path;

use base64::Engine;
use glam::{Mat3, Mat4, Quat, Vec2, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use prt_scene::{
    AnimatedScene, Animation, AnimationChannel, ChannelValues, Interpolation, Material,
    MaterialRun, MeshPart, Motion, Node, PathInterpolation, RigidKey, RigidTrack, SceneGraph,
    SceneMesh, SceneObject, Skin, SkinWeights, SkinnedRig, TriangleMesh,
};

use super::RawMesh;
use crate::{IoError, Limits, guard, read_file};

/// Extensions a file may list as required: they only add data this loader reads.
const SUPPORTED_EXTENSIONS: [&str; 1] = ["KHR_materials_emissive_strength"];

/// Loads a glTF file and the external buffers it references (relative to its folder).
pub(crate) fn load_scene_file(path: &Path, limits: &Limits) -> Result<SceneGraph, IoError> {
    let bytes = read_file(path, limits)?;
    load_scene_bytes(&bytes, path.parent(), path, limits)
}

/// Parses glTF held in memory. External buffers are read from `base_dir`; with `None`
/// they are an error.
pub(crate) fn load_scene_bytes(
    bytes: &[u8],
    base_dir: Option<&Path>,
    path: &Path,
    limits: &Limits,
) -> Result<SceneGraph, IoError> {
    if bytes.starts_with(b"glTF") {
        // `gltf` subtracts the 12-byte header from the declared length unchecked.
        let declared = bytes
            .get(8..12)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
        match declared {
            Some(n) if (12..=bytes.len()).contains(&n) => {}
            Some(n) => {
                return Err(IoError::invalid(
                    path,
                    format!(
                        "glb header declares {n} bytes, the file has {}",
                        bytes.len()
                    ),
                ));
            }
            None => return Err(IoError::invalid(path, "truncated glb header")),
        }
    }
    let gltf = guard(path, "gltf", || {
        let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| {
            IoError::invalid(path, format!("gltf: {}", e.to_string().to_lowercase()))
        })?;
        validate_json(&gltf, path)?;
        Ok(gltf)
    })?;
    if let Some(ext) = gltf
        .document
        .extensions_required()
        .find(|e| !SUPPORTED_EXTENSIONS.contains(e))
    {
        return Err(IoError::unsupported(
            path,
            format!("required extension '{ext}'"),
        ));
    }
    let buffers = load_buffers(&gltf, base_dir, path, limits)?;
    check_views_and_accessors(&gltf.document, &buffers, path, limits)?;
    guard(path, "gltf", || {
        build_scene(&gltf.document, &buffers, path, limits)
    })
}

/// The `gltf` crate's JSON validation (references in range, required fields), except that
/// a missing `min` / `max` on POSITION accessors is tolerated: the spec requires them,
/// but exporters omit them and nothing here uses them.
fn validate_json(gltf: &gltf::Gltf, path: &Path) -> Result<(), IoError> {
    use gltf::json::validation::{Error, Validate};
    let root = gltf.document.as_json();
    let mut errors = Vec::new();
    // gltf-json's POSITION min/max hook indexes accessors before checking the index.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if prim
                .attributes
                .values()
                .any(|a| a.value() >= root.accessors.len())
            {
                return Err(IoError::invalid(
                    path,
                    format!(
                        "gltf: meshes[{m}].primitives[{p}].attributes: accessor index out of bounds"
                    ),
                ));
            }
        }
    }
    root.validate(root, gltf::json::Path::new, &mut |p, e| {
        let p = p();
        let tolerated =
            e == Error::Missing && (p.as_str().ends_with(".min") || p.as_str().ends_with(".max"));
        if !tolerated {
            errors.push(format!("{p}: {e}"));
        }
    });
    // gltf-json does not validate animation channel targets, and `gltf` unwraps them.
    for (a, anim) in root.animations.iter().enumerate() {
        for (c, ch) in anim.channels.iter().enumerate() {
            if ch.target.node.value() >= root.nodes.len() {
                errors.push(format!(
                    "animations[{a}].channels[{c}].target.node: index out of bounds"
                ));
            }
            if !matches!(ch.target.path, gltf::json::validation::Checked::Valid(_)) {
                errors.push(format!(
                    "animations[{a}].channels[{c}].target.path: invalid value"
                ));
            }
        }
    }
    if errors.is_empty() {
        return Ok(());
    }
    errors.truncate(5);
    Err(IoError::invalid(
        path,
        format!("gltf: invalid gltf: {}", errors.join("; ").to_lowercase()),
    ))
}

fn load_buffers(
    gltf: &gltf::Gltf,
    base_dir: Option<&Path>,
    path: &Path,
    limits: &Limits,
) -> Result<Vec<Vec<u8>>, IoError> {
    let mut out = Vec::new();
    for buffer in gltf.document.buffers() {
        let k = buffer.index();
        if buffer.length() as u64 > limits.max_file_bytes {
            return Err(IoError::limit(
                path,
                format!(
                    "buffer {k} declares {} bytes, limit {}",
                    buffer.length(),
                    limits.max_file_bytes
                ),
            ));
        }
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(|| {
                IoError::invalid(
                    path,
                    format!("buffer {k} refers to a missing glb bin chunk"),
                )
            })?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                let (_, payload) = uri.split_once(";base64,").ok_or_else(|| {
                    IoError::unsupported(path, format!("buffer {k}: data uri that is not base64"))
                })?;
                base64::engine::general_purpose::STANDARD
                    .decode(payload)
                    .map_err(|e| {
                        IoError::invalid(path, format!("buffer {k}: bad base64 data uri: {e}"))
                    })?
            }
            gltf::buffer::Source::Uri(uri) => {
                let dir = base_dir.ok_or_else(|| {
                    IoError::unsupported(
                        path,
                        format!("buffer {k}: external uri '{uri}' when loading from memory"),
                    )
                })?;
                let file = dir.join(percent_decode(uri));
                read_file(&file, limits).map_err(|e| match e {
                    IoError::Io { source, .. } => {
                        IoError::invalid(path, format!("buffer {k}: cannot read '{uri}': {source}"))
                    }
                    other => other,
                })?
            }
        };
        if data.len() < buffer.length() {
            return Err(IoError::invalid(
                path,
                format!(
                    "buffer {k} declares {} bytes but holds only {}",
                    buffer.length(),
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

fn percent_decode(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Ok(v) =
                u8::from_str_radix(std::str::from_utf8(&b[i + 1..i + 3]).unwrap_or("zz"), 16)
        {
            out.push(v);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn component_bytes(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn check_views_and_accessors(
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    path: &Path,
    limits: &Limits,
) -> Result<(), IoError> {
    for view in doc.views() {
        let b = view.buffer();
        let end = view.offset().checked_add(view.length());
        if end.is_none_or(|e| e > b.length() || e > buffers[b.index()].len()) {
            return Err(IoError::invalid(
                path,
                format!(
                    "buffer view {} ({} bytes at {}) runs past buffer {}",
                    view.index(),
                    view.length(),
                    view.offset(),
                    b.index()
                ),
            ));
        }
        if let Some(s) = view.stride()
            && !(4..=252).contains(&s)
        {
            return Err(IoError::invalid(
                path,
                format!("buffer view {} has byte stride {s}", view.index()),
            ));
        }
    }
    for acc in doc.accessors() {
        let k = acc.index();
        if acc.sparse().is_some() {
            return Err(IoError::unsupported(
                path,
                format!("accessor {k} is sparse"),
            ));
        }
        limits.check_accessor(path, k, acc.count() as u64)?;
        let Some(view) = acc.view() else { continue };
        if acc.count() == 0 {
            continue;
        }
        let elem = acc.size();
        let stride = view.stride().unwrap_or(elem);
        let need = (acc.count() - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(elem))
            .and_then(|x| x.checked_add(acc.offset()));
        if stride < elem || need.is_none_or(|n| n > view.length()) {
            return Err(IoError::invalid(
                path,
                format!(
                    "accessor {k} ({} elements of {elem} bytes) runs past buffer view {}",
                    acc.count(),
                    view.index()
                ),
            ));
        }
        if acc.offset() % component_bytes(acc.data_type()) != 0 {
            return Err(IoError::invalid(
                path,
                format!("accessor {k} is misaligned"),
            ));
        }
    }
    Ok(())
}

/// Checks an accessor's shape before a typed read. `what` names it in messages.
fn expect(
    acc: &gltf::Accessor,
    dims: Dimensions,
    types: &[DataType],
    path: &Path,
    what: &str,
) -> Result<(), IoError> {
    if acc.dimensions() != dims || !types.contains(&acc.data_type()) {
        return Err(IoError::invalid(
            path,
            format!(
                "{what}: accessor {} is {:?} {:?}, expected {dims:?} of {types:?}",
                acc.index(),
                acc.dimensions(),
                acc.data_type()
            ),
        ));
    }
    if acc.view().is_none() {
        return Err(IoError::unsupported(
            path,
            format!("{what}: accessor {} has no buffer view", acc.index()),
        ));
    }
    Ok(())
}

fn build_scene(
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    path: &Path,
    limits: &Limits,
) -> Result<SceneGraph, IoError> {
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|v| v.as_slice());
    let mut scene = SceneGraph::default();

    for node in doc.nodes() {
        let (t, r, s) = node.transform().decomposed();
        let rotation = Quat::from_array(r);
        let n = Node {
            name: node.name().map(str::to_string),
            translation: Vec3::from_array(t),
            rotation: if rotation.is_finite() && rotation.length() > 0.0 {
                rotation.normalize()
            } else {
                Quat::IDENTITY
            },
            scale: Vec3::from_array(s),
            children: node.children().map(|c| c.index()).collect(),
            mesh: node.mesh().map(|m| m.index()),
            skin: node.skin().map(|s| s.index()),
        };
        if !n.translation.is_finite() || !n.scale.is_finite() {
            return Err(IoError::invalid(
                path,
                format!("node {} has a non-finite transform", node.index()),
            ));
        }
        scene.nodes.push(n);
    }
    scene.roots = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().map(|n| n.index()).collect(),
        None => {
            let mut child = vec![false; scene.nodes.len()];
            scene
                .nodes
                .iter()
                .flat_map(|n| &n.children)
                .for_each(|&c| child[c] = true);
            (0..scene.nodes.len()).filter(|&i| !child[i]).collect()
        }
    };

    for mat in doc.materials() {
        let base = mat.pbr_metallic_roughness().base_color_factor();
        let strength = mat.emissive_strength().unwrap_or(1.0);
        let emission = Vec3::from_array(mat.emissive_factor()) * strength;
        let albedo = Vec3::new(base[0], base[1], base[2]);
        if !albedo.is_finite() || !emission.is_finite() || emission.min_element() < 0.0 {
            return Err(IoError::invalid(
                path,
                format!(
                    "material {} has a non-finite or negative color or emission",
                    mat.index().unwrap_or(0)
                ),
            ));
        }
        scene.materials.push(Material {
            albedo: albedo.clamp(Vec3::ZERO, Vec3::ONE),
            emission,
            ..Material::default()
        });
    }

    for mesh in doc.meshes() {
        let material = mesh
            .primitives()
            .find(|p| {
                matches!(
                    p.mode(),
                    Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
                )
            })
            .and_then(|p| p.material().index());
        let mut positions: Vec<Vec3> = Vec::new();
        let mut normals: Option<Vec<Vec3>> = Some(Vec::new());
        let mut uvs: Option<Vec<Vec2>> = Some(Vec::new());
        let mut joints: Vec<[u16; 4]> = Vec::new();
        let mut weights: Vec<[f32; 4]> = Vec::new();
        let mut skinned = false;
        let mut triangles = Vec::new();
        let mut parts = Vec::new();
        for prim in mesh.primitives() {
            let what = format!("mesh {} primitive {}", mesh.index(), prim.index());
            if !matches!(
                prim.mode(),
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                continue;
            }
            let pos_acc = prim.get(&gltf::Semantic::Positions).ok_or_else(|| {
                IoError::invalid(path, format!("{what} has no POSITION attribute"))
            })?;
            expect(&pos_acc, Dimensions::Vec3, &[DataType::F32], path, &what)?;
            let n = pos_acc.count();
            let base = positions.len();
            limits.check_vertices(path, (base + n) as u64)?;
            parts.push(MeshPart {
                first_vertex: base,
                first_triangle: triangles.len(),
                material: prim.material().index(),
            });
            let reader = prim.reader(get);
            let read_err =
                |attr: &str| IoError::invalid(path, format!("{what}: cannot read {attr}"));
            positions.extend(
                reader
                    .read_positions()
                    .ok_or_else(|| read_err("positions"))?
                    .map(Vec3::from_array),
            );

            let attr_len_ok = |a: &gltf::Accessor| a.count() == n;
            match (&mut normals, prim.get(&gltf::Semantic::Normals)) {
                (Some(nv), Some(acc)) if attr_len_ok(&acc) => {
                    expect(&acc, Dimensions::Vec3, &[DataType::F32], path, &what)?;
                    nv.extend(
                        reader
                            .read_normals()
                            .ok_or_else(|| read_err("normals"))?
                            .map(Vec3::from_array),
                    );
                }
                _ => normals = None,
            }
            match (&mut uvs, prim.get(&gltf::Semantic::TexCoords(0))) {
                (Some(uv), Some(acc)) if attr_len_ok(&acc) => {
                    expect(
                        &acc,
                        Dimensions::Vec2,
                        &[DataType::F32, DataType::U8, DataType::U16],
                        path,
                        &what,
                    )?;
                    let it = reader
                        .read_tex_coords(0)
                        .ok_or_else(|| read_err("texture coordinates"))?;
                    uv.extend(it.into_f32().map(Vec2::from_array));
                }
                _ => uvs = None,
            }
            let (jacc, wacc) = (
                prim.get(&gltf::Semantic::Joints(0)),
                prim.get(&gltf::Semantic::Weights(0)),
            );
            match (jacc, wacc) {
                (Some(ja), Some(wa)) if attr_len_ok(&ja) && attr_len_ok(&wa) => {
                    expect(
                        &ja,
                        Dimensions::Vec4,
                        &[DataType::U8, DataType::U16],
                        path,
                        &what,
                    )?;
                    expect(
                        &wa,
                        Dimensions::Vec4,
                        &[DataType::F32, DataType::U8, DataType::U16],
                        path,
                        &what,
                    )?;
                    joints.resize(base, [0; 4]);
                    weights.resize(base, [1.0, 0.0, 0.0, 0.0]);
                    joints.extend(
                        reader
                            .read_joints(0)
                            .ok_or_else(|| read_err("joints"))?
                            .into_u16(),
                    );
                    weights.extend(
                        reader
                            .read_weights(0)
                            .ok_or_else(|| read_err("weights"))?
                            .into_f32(),
                    );
                    skinned = true;
                }
                _ => {
                    joints.resize(base + n, [0; 4]);
                    weights.resize(base + n, [1.0, 0.0, 0.0, 0.0]);
                }
            }

            let idx: Vec<u32> = match prim.indices() {
                Some(acc) => {
                    expect(
                        &acc,
                        Dimensions::Scalar,
                        &[DataType::U8, DataType::U16, DataType::U32],
                        path,
                        &what,
                    )?;
                    limits.check_faces(path, acc.count() as u64 / 3)?;
                    reader
                        .read_indices()
                        .ok_or_else(|| read_err("indices"))?
                        .into_u32()
                        .collect()
                }
                None => (0..n as u32).collect(),
            };
            if let Some(&i) = idx.iter().find(|&&i| i as usize >= n) {
                return Err(IoError::invalid(
                    path,
                    format!("{what}: index {i} out of range ({n} vertices)"),
                ));
            }
            let b = base as u32;
            match prim.mode() {
                Mode::Triangles => {
                    triangles.extend(idx.chunks_exact(3).map(|t| [t[0] + b, t[1] + b, t[2] + b]));
                }
                Mode::TriangleStrip => {
                    for k in 0..idx.len().saturating_sub(2) {
                        let t = if k % 2 == 0 {
                            [idx[k], idx[k + 1], idx[k + 2]]
                        } else {
                            [idx[k + 1], idx[k], idx[k + 2]]
                        };
                        triangles.push(t.map(|i| i + b));
                    }
                }
                _ => {
                    for k in 1..idx.len().saturating_sub(1) {
                        triangles.push([idx[0] + b, idx[k] + b, idx[k + 1] + b]);
                    }
                }
            }
            limits.check_faces(path, triangles.len() as u64)?;
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(IoError::invalid(
                path,
                format!("mesh {} vertex {i} has a non-finite position", mesh.index()),
            ));
        }
        let computed = prt_scene::area_weighted_normals(&positions, &triangles);
        let normals = match normals {
            Some(nv) if nv.len() == positions.len() => {
                if let Some(i) = nv.iter().position(|v| !v.is_finite()) {
                    return Err(IoError::invalid(
                        path,
                        format!("mesh {} vertex {i} has a non-finite normal", mesh.index()),
                    ));
                }
                nv.iter()
                    .zip(&computed)
                    .map(|(v, c)| v.try_normalize().unwrap_or(*c))
                    .collect()
            }
            _ => computed,
        };
        let uvs = uvs.filter(|u| u.len() == positions.len() && u.iter().all(|v| v.is_finite()));
        let mut tm = TriangleMesh {
            positions,
            normals,
            uvs,
            tangents: None,
            triangles,
        };
        tm.compute_tangents();
        let skin_weights = skinned.then(|| {
            let weights = weights
                .iter()
                .map(|w| {
                    let s: f32 = w.iter().sum();
                    if s.is_finite() && s > 0.0 {
                        w.map(|x| x / s)
                    } else {
                        [1.0, 0.0, 0.0, 0.0]
                    }
                })
                .collect();
            SkinWeights { joints, weights }
        });
        scene.meshes.push(SceneMesh {
            name: mesh.name().map(str::to_string),
            mesh: tm,
            skin_weights,
            material,
            parts,
        });
    }

    for skin in doc.skins() {
        let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        let inverse_bind_matrices = match skin.inverse_bind_matrices() {
            Some(acc) => {
                let what = format!("skin {}", skin.index());
                expect(&acc, Dimensions::Mat4, &[DataType::F32], path, &what)?;
                if acc.count() != joints.len() {
                    return Err(IoError::invalid(
                        path,
                        format!(
                            "{what}: {} inverse bind matrices for {} joints",
                            acc.count(),
                            joints.len()
                        ),
                    ));
                }
                let r = skin.reader(get);
                let m: Vec<Mat4> = r
                    .read_inverse_bind_matrices()
                    .ok_or_else(|| {
                        IoError::invalid(path, format!("{what}: cannot read inverse bind matrices"))
                    })?
                    .map(|m| Mat4::from_cols_array_2d(&m))
                    .collect();
                if !m.iter().all(|m| m.is_finite()) {
                    return Err(IoError::invalid(
                        path,
                        format!("{what}: non-finite inverse bind matrix"),
                    ));
                }
                m
            }
            None => vec![Mat4::IDENTITY; joints.len()],
        };
        scene.skins.push(Skin {
            name: skin.name().map(str::to_string),
            joints,
            inverse_bind_matrices,
        });
    }

    for anim in doc.animations() {
        let mut channels = Vec::new();
        for ch in anim.channels() {
            let what = format!("animation {} channel {}", anim.index(), ch.index());
            let property = ch.target().property();
            if property == gltf::animation::Property::MorphTargetWeights {
                continue;
            }
            let sampler = ch.sampler();
            expect(
                &sampler.input(),
                Dimensions::Scalar,
                &[DataType::F32],
                path,
                &what,
            )?;
            let out = sampler.output();
            let interpolation = match sampler.interpolation() {
                gltf::animation::Interpolation::Step => Interpolation::Step,
                gltf::animation::Interpolation::Linear => Interpolation::Linear,
                gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let reader = ch.reader(get);
            let times: Vec<f32> = reader
                .read_inputs()
                .ok_or_else(|| IoError::invalid(path, format!("{what}: cannot read times")))?
                .collect();
            let bad = || IoError::invalid(path, format!("{what}: cannot read values"));
            use gltf::animation::util::ReadOutputs;
            let values = match property {
                gltf::animation::Property::Rotation => {
                    expect(
                        &out,
                        Dimensions::Vec4,
                        &[
                            DataType::F32,
                            DataType::I8,
                            DataType::U8,
                            DataType::I16,
                            DataType::U16,
                        ],
                        path,
                        &what,
                    )?;
                    match reader.read_outputs().ok_or_else(bad)? {
                        ReadOutputs::Rotations(r) => ChannelValues::Rotation(
                            r.into_f32()
                                .map(|q| {
                                    let q = Quat::from_array(q);
                                    if q.is_finite() && q.length() > 0.0 {
                                        q.normalize()
                                    } else {
                                        Quat::IDENTITY
                                    }
                                })
                                .collect(),
                        ),
                        _ => return Err(bad()),
                    }
                }
                _ => {
                    expect(&out, Dimensions::Vec3, &[DataType::F32], path, &what)?;
                    match reader.read_outputs().ok_or_else(bad)? {
                        ReadOutputs::Translations(t) => {
                            ChannelValues::Translation(t.map(Vec3::from_array).collect())
                        }
                        ReadOutputs::Scales(s) => {
                            ChannelValues::Scale(s.map(Vec3::from_array).collect())
                        }
                        _ => return Err(bad()),
                    }
                }
            };
            let finite = match &values {
                ChannelValues::Translation(v) | ChannelValues::Scale(v) => {
                    v.iter().all(|x| x.is_finite())
                }
                ChannelValues::Rotation(_) => true,
            };
            if !finite {
                return Err(IoError::invalid(
                    path,
                    format!("{what}: non-finite keyframe value"),
                ));
            }
            channels.push(AnimationChannel {
                node: ch.target().node().index(),
                interpolation,
                times,
                values,
            });
        }
        scene.animations.push(Animation {
            name: anim.name().map(str::to_string),
            channels,
        });
    }

    scene.validate().map_err(|e| IoError::invalid(path, e))?;
    Ok(scene)
}

/// All mesh instances of the scene at rest, transformed to world space and merged
/// (normals by the inverse transpose; winding flipped under mirroring transforms).
pub(crate) fn flatten(path: &Path, scene: &SceneGraph) -> Result<RawMesh, IoError> {
    let world = scene.world_matrices();
    let mut raw = RawMesh {
        positions: Vec::new(),
        normals: Some(Vec::new()),
        uvs: Some(Vec::new()),
        triangles: Vec::new(),
    };
    for (i, node) in scene.nodes.iter().enumerate() {
        let Some(m) = node.mesh else { continue };
        let scene_mesh = &scene.meshes[m];
        let mesh = &scene_mesh.mesh;
        let base = raw.positions.len() as u32;
        // A skinned mesh ignores its node's transform (glTF 2.0 §3.7.3): pose it with the
        // joints' rest matrices instead.
        let joints = match (node.skin, &scene_mesh.skin_weights) {
            (Some(s), Some(w)) => Some((scene.skins[s].joint_matrices(&world), w)),
            _ => None,
        };
        let mut flip = false;
        match joints {
            Some((mats, w)) => {
                for (v, (&p, &n)) in mesh.positions.iter().zip(&mesh.normals).enumerate() {
                    let mut m = Mat4::ZERO;
                    for k in 0..4 {
                        if let Some(jm) = mats.get(w.joints[v][k] as usize) {
                            m += *jm * w.weights[v][k];
                        }
                    }
                    raw.positions.push(m.transform_point3(p));
                    if let Some(nv) = &mut raw.normals {
                        nv.push((Mat3::from_mat4(m).inverse().transpose() * n).normalize_or_zero());
                    }
                }
            }
            None => {
                let w = world[i];
                let nmat = Mat3::from_mat4(w).inverse().transpose();
                flip = Mat3::from_mat4(w).determinant() < 0.0;
                raw.positions
                    .extend(mesh.positions.iter().map(|&p| w.transform_point3(p)));
                if let Some(nv) = &mut raw.normals {
                    nv.extend(mesh.normals.iter().map(|&n| (nmat * n).normalize_or_zero()));
                }
            }
        }
        match (&mut raw.uvs, &mesh.uvs) {
            (Some(uv), Some(src)) => uv.extend_from_slice(src),
            _ => raw.uvs = None,
        }
        raw.triangles.extend(mesh.triangles.iter().map(|t| {
            let t = t.map(|k| k + base);
            if flip { [t[0], t[2], t[1]] } else { t }
        }));
    }
    if raw.triangles.is_empty() {
        return Err(IoError::invalid(
            path,
            "the scene contains no triangle meshes",
        ));
    }
    Ok(raw)
}

/// Loads a glTF 2.0 scene (`.gltf` or `.glb`): nodes, meshes in their local space,
/// skins and animations.
pub fn load_gltf_scene(path: impl AsRef<Path>) -> Result<SceneGraph, IoError> {
    load_gltf_scene_with(path, &Limits::default())
}

/// [`load_gltf_scene`] with explicit limits.
pub fn load_gltf_scene_with(
    path: impl AsRef<Path>,
    limits: &Limits,
) -> Result<SceneGraph, IoError> {
    load_scene_file(path.as_ref(), limits)
}

/// Parses a glTF 2.0 scene held in memory (`.glb` bytes, or `.gltf` JSON with data-URI
/// buffers); `path` names it in error messages.
pub fn load_gltf_scene_from_bytes(
    bytes: &[u8],
    path: &Path,
    limits: &Limits,
) -> Result<SceneGraph, IoError> {
    load_scene_bytes(bytes, None, path, limits)
}

/// Loads a glTF 2.0 file as an [`AnimatedScene`]: one object per node with a mesh, named
/// after the node (or its mesh). Skinned nodes become [`Motion::Skinned`] (the whole node
/// graph as the skeleton, the first animation that moves one of the skin's joints); nodes
/// moved by TRS channels (their own or an ancestor's) become [`Motion::Rigid`], one key per
/// distinct channel time of the first animation that moves them, the node's world
/// transform sampled there (linear translations, slerped rotations; a constant
/// non-uniform scale is baked into the mesh, an animated scale is held at its first key);
/// all other nodes are [`Motion::Static`] with the mesh baked into world space. Materials
/// come from `baseColorFactor` (albedo) and `emissiveFactor` × `KHR_materials_emissive_strength`
/// (emission). The period is the longest animation's duration.
pub fn load_gltf_animated(path: impl AsRef<Path>) -> Result<AnimatedScene, IoError> {
    let path = path.as_ref();
    let scene = load_scene_file(path, &Limits::default())?;
    animated_from_scene(&scene, path)
}

/// [`load_gltf_animated`] for glTF held in memory (as [`load_gltf_scene_from_bytes`]).
pub fn load_gltf_animated_from_bytes(
    bytes: &[u8],
    path: &Path,
    limits: &Limits,
) -> Result<AnimatedScene, IoError> {
    let scene = load_scene_bytes(bytes, None, path, limits)?;
    animated_from_scene(&scene, path)
}

/// Relative tolerance under which a scale counts as uniform.
const TOL_UNIFORM_SCALE: f32 = 1e-4;

fn animated_from_scene(scene: &SceneGraph, path: &Path) -> Result<AnimatedScene, IoError> {
    let mut parent = vec![None; scene.nodes.len()];
    for (i, n) in scene.nodes.iter().enumerate() {
        for &c in &n.children {
            parent[c] = Some(i);
        }
    }
    let world = scene.world_matrices();
    // The skeleton of skinned objects: the node graph without meshes and materials.
    let skeleton = SceneGraph {
        nodes: scene
            .nodes
            .iter()
            .map(|n| Node {
                mesh: None,
                ..n.clone()
            })
            .collect(),
        roots: scene.roots.clone(),
        meshes: Vec::new(),
        skins: scene.skins.clone(),
        animations: scene.animations.clone(),
        materials: Vec::new(),
    };
    let mut objects = Vec::new();
    for (i, node) in scene.nodes.iter().enumerate() {
        let Some(m) = node.mesh else { continue };
        let name = node
            .name
            .clone()
            .or_else(|| scene.meshes[m].name.clone())
            .unwrap_or_else(|| format!("node{i}"));
        // A mesh whose primitives have different materials becomes one object per run of
        // primitives of one material, in order (so the vertices keep the file's order).
        let runs = scene.meshes[m].material_runs();
        for (k, run) in runs.iter().enumerate() {
            let (sm, name) = if runs.len() == 1 {
                (std::borrow::Cow::Borrowed(&scene.meshes[m]), name.clone())
            } else {
                let part = mesh_part(&scene.meshes[m], run);
                (std::borrow::Cow::Owned(part), format!("{name}.{k}"))
            };
            objects.push(scene_object(
                scene,
                (&parent, &world, &skeleton),
                i,
                &sm,
                name,
            ));
        }
    }
    if objects.is_empty() {
        return Err(IoError::invalid(
            path,
            "the scene contains no triangle meshes",
        ));
    }
    let out = AnimatedScene {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        objects,
        period: scene
            .animations
            .iter()
            .map(Animation::duration)
            .fold(0.0, f32::max),
        textures: Vec::new(),
    };
    out.validate().map_err(|e| IoError::invalid(path, e))?;
    Ok(out)
}

/// The object of node `i` carrying scene mesh `sm` (the node's mesh, or one material run of
/// it), with the skeleton, rigid animation or world transform that moves it.
fn scene_object(
    scene: &SceneGraph,
    (parent, world, skeleton): (&[Option<usize>], &[Mat4], &SceneGraph),
    i: usize,
    sm: &SceneMesh,
    name: String,
) -> SceneObject {
    let node = &scene.nodes[i];
    let moves = |a: usize, nodes: &[usize]| {
        scene.animations[a]
            .channels
            .iter()
            .any(|c| nodes.contains(&c.node))
    };
    let material = sm.material.map(|k| scene.materials[k]).unwrap_or_default();
    let mut chain = vec![i];
    while let Some(p) = parent[*chain.last().expect("non-empty")] {
        chain.push(p);
    }
    let (mesh, motion) = match (node.skin, &sm.skin_weights) {
        (Some(skin), Some(weights)) => {
            let joints = &scene.skins[skin].joints;
            let animation = (0..scene.animations.len()).find(|&a| moves(a, joints));
            (
                sm.mesh.clone(),
                Motion::Skinned(SkinnedRig {
                    skeleton: skeleton.clone(),
                    skin,
                    animation,
                    weights: weights.clone(),
                }),
            )
        }
        _ => match (0..scene.animations.len()).find(|&a| moves(a, &chain)) {
            None => (transformed(&sm.mesh, world[i]), Motion::Static),
            Some(a) => rigid_object(scene, a, i, &chain, &sm.mesh),
        },
    };
    SceneObject {
        name,
        mesh,
        material,
        motion,
    }
}

/// A run of `sm`'s primitives (whose triangles use only the run's vertices) as a mesh of
/// its own with the run's material.
fn mesh_part(sm: &SceneMesh, run: &MaterialRun) -> SceneMesh {
    let (verts, tris, material) = (run.vertices.clone(), run.triangles.clone(), run.material);
    let m = &sm.mesh;
    let base = verts.start as u32;
    // The tangents were computed over the merged mesh, per vertex from its own triangles,
    // which all lie in the vertex's part: the slice is what the part alone would give.
    let mesh = TriangleMesh {
        positions: m.positions[verts.clone()].to_vec(),
        normals: m.normals[verts.clone()].to_vec(),
        uvs: m.uvs.as_ref().map(|u| u[verts.clone()].to_vec()),
        tangents: m.tangents.as_ref().map(|t| t[verts.clone()].to_vec()),
        triangles: m.triangles[tris]
            .iter()
            .map(|t| t.map(|v| v - base))
            .collect(),
    };
    SceneMesh {
        name: sm.name.clone(),
        mesh,
        skin_weights: sm.skin_weights.as_ref().map(|w| SkinWeights {
            joints: w.joints[verts.clone()].to_vec(),
            weights: w.weights[verts].to_vec(),
        }),
        material,
        parts: Vec::new(),
    }
}

/// The mesh moved by `m` (normals by the inverse transpose, winding flipped by mirrors).
fn transformed(mesh: &TriangleMesh, m: Mat4) -> TriangleMesh {
    let nmat = Mat3::from_mat4(m).inverse().transpose();
    let flip = Mat3::from_mat4(m).determinant() < 0.0;
    let mut out = mesh.clone();
    out.positions = mesh
        .positions
        .iter()
        .map(|&p| m.transform_point3(p))
        .collect();
    out.normals = mesh
        .normals
        .iter()
        .map(|&n| (nmat * n).try_normalize().unwrap_or(Vec3::Y))
        .collect();
    out.tangents = None;
    if flip {
        out.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    }
    out
}

/// Node `i` moved by animation `a` (through any node of `chain`, `i` and its ancestors) as
/// a rigid track sampled at the channel times.
fn rigid_object(
    scene: &SceneGraph,
    a: usize,
    i: usize,
    chain: &[usize],
    mesh: &TriangleMesh,
) -> (TriangleMesh, Motion) {
    let mut times: Vec<f32> = scene.animations[a]
        .channels
        .iter()
        .filter(|c| chain.contains(&c.node))
        .flat_map(|c| c.times.iter().copied())
        .filter(|t| t.is_finite())
        .collect();
    times.sort_by(f32::total_cmp);
    times.dedup();
    let samples: Vec<(f32, Vec3, Quat, Vec3)> = times
        .iter()
        .map(|&t| {
            let w = scene.world_matrices_of(&scene.posed_nodes(a, t))[i];
            let (s, r, tr) = w.to_scale_rotation_translation();
            (t, tr, r.normalize(), s)
        })
        .collect();
    let s0 = samples.first().map_or(Vec3::ONE, |k| k.3);
    let uniform = (s0 - Vec3::splat(s0.x)).abs().max_element()
        <= TOL_UNIFORM_SCALE * s0.abs().max_element()
        && s0.x > 0.0;
    let (mesh, scale) = if uniform {
        (mesh.clone(), s0.x)
    } else {
        (transformed(mesh, Mat4::from_scale(s0)), 1.0)
    };
    let keys = samples
        .into_iter()
        .map(|(time, translation, rotation, _)| RigidKey {
            time,
            translation,
            rotation,
        })
        .collect();
    (
        mesh,
        Motion::Rigid(RigidTrack {
            keys,
            period: None,
            interpolation: PathInterpolation::Linear,
            scale,
        }),
    )
}

#[cfg(test)]
mod animated_tests {
    use super::*;
    use base64::Engine;

    /// f32 round-off of a few transforms of unit-size values.
    const TOL: f32 = 1e-5;

    /// A glTF with one triangle mesh instanced by three nodes: static (translated by +2 x),
    /// animated (translation channel 0 → (0, 1, 0) over 2 s), and skinned to one joint that
    /// the same sampler moves; one emissive material with `KHR_materials_emissive_strength`.
    fn tiny_gltf() -> String {
        let mut bin = Vec::new();
        let f = |bin: &mut Vec<u8>, v: &[f32]| v.iter().for_each(|x| bin.extend(x.to_le_bytes()));
        f(&mut bin, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]); // positions, 36 B
        f(&mut bin, &[0.0, 2.0]); // times, 8 B at 36
        f(&mut bin, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]); // translations, 24 B at 44
        bin.extend([0u8; 12]); // joints u8 × 4 × 3, 12 B at 68
        f(&mut bin, &[1.0, 0.0, 0.0, 0.0].repeat(3)); // weights, 48 B at 80
        f(&mut bin, &Mat4::IDENTITY.to_cols_array()); // inverse bind, 64 B at 128
        let uri = format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bin)
        );
        format!(
            r#"{{
  "asset": {{"version": "2.0"}},
  "extensionsUsed": ["KHR_materials_emissive_strength"],
  "buffers": [{{"byteLength": {len}, "uri": "{uri}"}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 36}},
    {{"buffer": 0, "byteOffset": 36, "byteLength": 8}},
    {{"buffer": 0, "byteOffset": 44, "byteLength": 24}},
    {{"buffer": 0, "byteOffset": 68, "byteLength": 12}},
    {{"buffer": 0, "byteOffset": 80, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 128, "byteLength": 64}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}},
    {{"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [2]}},
    {{"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"}},
    {{"bufferView": 3, "componentType": 5121, "count": 3, "type": "VEC4"}},
    {{"bufferView": 4, "componentType": 5126, "count": 3, "type": "VEC4"}},
    {{"bufferView": 5, "componentType": 5126, "count": 1, "type": "MAT4"}}
  ],
  "materials": [{{
    "pbrMetallicRoughness": {{"baseColorFactor": [0.25, 0.5, 0.75, 1.0]}},
    "emissiveFactor": [1.0, 0.5, 0.0],
    "extensions": {{"KHR_materials_emissive_strength": {{"emissiveStrength": 4.0}}}}
  }}],
  "meshes": [
    {{"name": "tri", "primitives": [{{"attributes": {{"POSITION": 0}}, "material": 0}}]}},
    {{"name": "skinned", "primitives": [{{"attributes": {{"POSITION": 0, "JOINTS_0": 3, "WEIGHTS_0": 4}}}}]}}
  ],
  "skins": [{{"joints": [3], "inverseBindMatrices": 5}}],
  "nodes": [
    {{"name": "still", "mesh": 0, "translation": [2, 0, 0]}},
    {{"name": "mover", "mesh": 0}},
    {{"name": "body", "mesh": 1, "skin": 0}},
    {{"name": "joint"}}
  ],
  "scenes": [{{"nodes": [0, 1, 2, 3]}}],
  "animations": [{{
    "samplers": [{{"input": 1, "output": 2, "interpolation": "LINEAR"}}],
    "channels": [
      {{"sampler": 0, "target": {{"node": 1, "path": "translation"}}}},
      {{"sampler": 0, "target": {{"node": 3, "path": "translation"}}}}
    ]
  }}]
}}"#,
            len = bin.len()
        )
    }

    /// A mesh of three one-triangle primitives with materials grey, light, grey: three
    /// objects in primitive order, each with its own material and vertices (the merged mesh
    /// took the first primitive's material for all three); the same primitives with one
    /// material stay one object.
    #[test]
    fn primitives_of_different_materials_become_objects_in_order() {
        let gltf = |mats: [u32; 3]| {
            format!(
                r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0, "name": "m"}}],
  "meshes": [{{"primitives": [
    {{"attributes": {{"POSITION": 0}}, "indices": 3, "material": {}}},
    {{"attributes": {{"POSITION": 1}}, "indices": 4, "material": {}}},
    {{"attributes": {{"POSITION": 2}}, "indices": 5, "material": {}}}]}}],
  "materials": [{{"pbrMetallicRoughness": {{"baseColorFactor": [0.5, 0.5, 0.5, 1]}}}},
                {{"emissiveFactor": [1, 1, 1]}}],
  "buffers": [{{"byteLength": 132, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AACAPwAAAAAAAIA/AAAAAAAAgD8AAIA/AAAAAAAAAAAAAABAAACAPwAAAAAAAABAAAAAAAAAgD8AAABAAAABAAIAAAAAAAEAAgAAAAAAAQACAAAA"}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 108}},
                  {{"buffer": 0, "byteOffset": 108, "byteLength": 24}}],
  "accessors": [
    {{"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 1], "max": [1, 1, 1]}},
    {{"bufferView": 0, "byteOffset": 72, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 2], "max": [1, 1, 2]}},
    {{"bufferView": 1, "byteOffset": 0, "componentType": 5123, "count": 3, "type": "SCALAR"}},
    {{"bufferView": 1, "byteOffset": 8, "componentType": 5123, "count": 3, "type": "SCALAR"}},
    {{"bufferView": 1, "byteOffset": 16, "componentType": 5123, "count": 3, "type": "SCALAR"}}]}}"#,
                mats[0], mats[1], mats[2]
            )
        };
        let path = Path::new("parts.gltf");
        let scene =
            load_gltf_animated_from_bytes(gltf([0, 1, 0]).as_bytes(), path, &Limits::default())
                .unwrap();
        let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["m.0", "m.1", "m.2"]);
        for (k, o) in scene.objects.iter().enumerate() {
            assert_eq!(o.material.is_emissive(), k == 1, "object {k}");
            assert_eq!(o.mesh.triangles, [[0, 1, 2]]);
            assert_eq!(o.mesh.positions.len(), 3);
            assert!((o.mesh.positions[1] - Vec3::new(1.0, 0.0, k as f32)).length() < TOL);
        }
        let one =
            load_gltf_animated_from_bytes(gltf([0, 0, 0]).as_bytes(), path, &Limits::default())
                .unwrap();
        assert_eq!(one.objects.len(), 1);
        assert_eq!(one.objects[0].name, "m");
        assert_eq!(
            one.objects[0].mesh.triangles,
            [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
        );
    }

    #[test]
    fn objects_motions_and_materials_of_a_tiny_gltf() {
        let text = tiny_gltf();
        let path = Path::new("tiny.gltf");
        let scene =
            load_gltf_animated_from_bytes(text.as_bytes(), path, &Limits::default()).unwrap();
        assert_eq!(scene.name, "tiny");
        assert_eq!(scene.objects.len(), 3);
        assert!((scene.period - 2.0).abs() < TOL);
        let [still, mover, body] = [&scene.objects[0], &scene.objects[1], &scene.objects[2]];
        assert_eq!(
            (still.name.as_str(), mover.name.as_str(), body.name.as_str()),
            ("still", "mover", "body")
        );
        // Static: baked into world space.
        assert!(still.motion.is_static());
        assert!((still.mesh.positions[1] - Vec3::new(3.0, 0.0, 0.0)).length() < TOL);
        // Rigid: keys at the channel times, halfway at t = 1.
        let Motion::Rigid(track) = &mover.motion else {
            panic!("mover is not rigid: {:?}", mover.motion)
        };
        assert_eq!(track.keys.len(), 2);
        let mid = track.sample(1.0).transform_point3(Vec3::ZERO);
        assert!((mid - Vec3::new(0.0, 0.5, 0.0)).length() < TOL, "{mid}");
        // Skinned: the whole graph as the skeleton, animated by the channel on its joint.
        let Motion::Skinned(rig) = &body.motion else {
            panic!("body is not skinned")
        };
        assert_eq!((rig.skin, rig.animation), (0, Some(0)));
        assert!(rig.skeleton.meshes.is_empty());
        // Material: base colour and emission × strength; the skinned mesh has none.
        assert_eq!(still.material.albedo, Vec3::new(0.25, 0.5, 0.75));
        assert_eq!(still.material.emission, Vec3::new(4.0, 2.0, 0.0));
        assert!(still.material.is_emissive());
        assert_eq!(body.material, Material::default());
    }

    #[test]
    fn negative_emission_is_rejected() {
        let text = tiny_gltf().replace("[1.0, 0.5, 0.0]", "[1.0, -0.5, 0.0]");
        let e = load_gltf_animated_from_bytes(
            text.as_bytes(),
            Path::new("bad.gltf"),
            &Limits::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("material 0"), "{e}");
    }
}
