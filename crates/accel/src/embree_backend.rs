//! The Embree 3 backend, over the raw C API of the `embree` crate (`embree::sys`).
//!
//! The crate's safe wrappers tie a committed scene to borrows of its scene and device, which
//! cannot live together in one owned struct, so this module owns the raw handles itself and
//! releases them in `Drop`. All `unsafe` of `prt-accel` is here; each block says why it holds.
#![allow(unsafe_code)]

use std::ptr;

use embree::sys::{
    RTCBufferType, RTCDevice, RTCError, RTCFormat, RTCGeometryType, RTCHit, RTCIntersectContext,
    RTCIntersectContextFlags, RTCRay, RTCRayHit, RTCScene, rtcAttachGeometry, rtcCommitGeometry,
    rtcCommitScene, rtcGetDeviceError, rtcIntersect1, rtcNewDevice, rtcNewGeometry, rtcNewScene,
    rtcOccluded1, rtcReleaseDevice, rtcReleaseGeometry, rtcReleaseScene, rtcSetNewGeometryBuffer,
};
use glam::{Vec2, Vec3};
use prt_geom::{Ray, Sphere, TriangleEdges};

use crate::{AccelError, Geometry, Hit, PrimKind};

const INVALID_ID: u32 = u32::MAX;

pub(crate) struct EmbreeScene {
    device: RTCDevice,
    scene: RTCScene,
    tri_geom_id: u32,
    sphere_geom_id: u32,
    /// Our copy of the triangles, for normals computed exactly as the other backends do.
    tris: Vec<TriangleEdges>,
    spheres: Vec<Sphere>,
}

// SAFETY: Embree documents a committed scene as safe to query from any number of threads at
// once (rtcIntersect1 / rtcOccluded1 take the scene by value and never mutate it); the handles
// are only mutated during `build`, before the value exists, and released once in `Drop`.
unsafe impl Send for EmbreeScene {}
// SAFETY: as for `Send`.
unsafe impl Sync for EmbreeScene {}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: both handles came from rtcNew* in `build`, are non-null, and each holds the
        // single reference this struct owns; the scene is released before its device.
        unsafe {
            rtcReleaseScene(self.scene);
            rtcReleaseDevice(self.device);
        }
    }
}

fn check(device: RTCDevice, what: &str) -> Result<(), AccelError> {
    // SAFETY: `device` is a live device handle.
    let err = unsafe { rtcGetDeviceError(device) };
    if err == RTCError::NONE {
        Ok(())
    } else {
        Err(AccelError::Backend(format!(
            "embree: {what} failed with {err:?}"
        )))
    }
}

fn context() -> RTCIntersectContext {
    // rtcInitIntersectContext is an inline C function; this is its body for Embree 3.13 with
    // RTC_MAX_INSTANCE_LEVEL_COUNT = 1 (Debian's build).
    RTCIntersectContext {
        flags: RTCIntersectContextFlags::INCOHERENT,
        filter: None,
        instID: [INVALID_ID; 1],
    }
}

#[inline(always)]
fn rtc_ray(ray: &Ray, t_max: f32) -> RTCRay {
    RTCRay {
        org_x: ray.origin.x,
        org_y: ray.origin.y,
        org_z: ray.origin.z,
        tnear: 0.0,
        dir_x: ray.dir.x,
        dir_y: ray.dir.y,
        dir_z: ray.dir.z,
        time: 0.0,
        tfar: t_max,
        mask: u32::MAX,
        id: 0,
        flags: 0,
    }
}

impl EmbreeScene {
    pub(crate) fn build(g: &Geometry<'_>) -> Result<Self, AccelError> {
        // SAFETY: a null config string asks for the default device.
        let device = unsafe { rtcNewDevice(ptr::null()) };
        if device.is_null() {
            return Err(AccelError::Backend(
                "embree: rtcNewDevice returned null".into(),
            ));
        }
        // SAFETY: `device` is live; from here on `me` owns and releases it.
        let scene = unsafe { rtcNewScene(device) };
        let mut me = EmbreeScene {
            device,
            scene,
            tri_geom_id: INVALID_ID,
            sphere_geom_id: INVALID_ID,
            tris: Vec::new(),
            spheres: g.spheres.to_vec(),
        };
        check(device, "rtcNewScene")?;
        if !g.triangles.is_empty() {
            me.tris = g
                .triangles
                .iter()
                .map(|t| {
                    let p = |i: u32| g.positions[i as usize];
                    TriangleEdges::new(p(t[0]), p(t[1]), p(t[2]))
                })
                .collect();
            // SAFETY: the buffers returned by rtcSetNewGeometryBuffer hold `count` items of
            // the given stride (Embree pads vertex buffers for its 16-byte loads); we write
            // exactly that many, then commit, attach (the scene takes its own reference) and
            // release ours. Indices were validated against `positions` by `Bvh::build`.
            unsafe {
                let geom = rtcNewGeometry(device, RTCGeometryType::TRIANGLE);
                check(device, "rtcNewGeometry(TRIANGLE)")?;
                let n_v = g.positions.len();
                let vb = rtcSetNewGeometryBuffer(
                    geom,
                    RTCBufferType::VERTEX,
                    0,
                    RTCFormat::FLOAT3,
                    12,
                    n_v,
                ) as *mut f32;
                let ib = rtcSetNewGeometryBuffer(
                    geom,
                    RTCBufferType::INDEX,
                    0,
                    RTCFormat::UINT3,
                    12,
                    g.triangles.len(),
                ) as *mut u32;
                if vb.is_null() || ib.is_null() {
                    rtcReleaseGeometry(geom);
                    return Err(AccelError::Backend(
                        "embree: cannot allocate mesh buffers".into(),
                    ));
                }
                let verts = std::slice::from_raw_parts_mut(vb, 3 * n_v);
                for (dst, p) in verts.chunks_exact_mut(3).zip(g.positions) {
                    dst.copy_from_slice(&p.to_array());
                }
                let idx = std::slice::from_raw_parts_mut(ib, 3 * g.triangles.len());
                for (dst, t) in idx.chunks_exact_mut(3).zip(g.triangles) {
                    dst.copy_from_slice(t);
                }
                rtcCommitGeometry(geom);
                me.tri_geom_id = rtcAttachGeometry(scene, geom);
                rtcReleaseGeometry(geom);
                check(device, "triangle geometry")?;
            }
        }
        if !g.spheres.is_empty() {
            // SAFETY: as for the triangles: one FLOAT4 (x, y, z, r) item per sphere.
            unsafe {
                let geom = rtcNewGeometry(device, RTCGeometryType::SPHERE_POINT);
                check(device, "rtcNewGeometry(SPHERE_POINT)")?;
                let vb = rtcSetNewGeometryBuffer(
                    geom,
                    RTCBufferType::VERTEX,
                    0,
                    RTCFormat::FLOAT4,
                    16,
                    g.spheres.len(),
                ) as *mut f32;
                if vb.is_null() {
                    rtcReleaseGeometry(geom);
                    return Err(AccelError::Backend(
                        "embree: cannot allocate sphere buffer".into(),
                    ));
                }
                let verts = std::slice::from_raw_parts_mut(vb, 4 * g.spheres.len());
                for (dst, s) in verts.chunks_exact_mut(4).zip(g.spheres) {
                    dst.copy_from_slice(&[s.center.x, s.center.y, s.center.z, s.radius]);
                }
                rtcCommitGeometry(geom);
                me.sphere_geom_id = rtcAttachGeometry(scene, geom);
                rtcReleaseGeometry(geom);
                check(device, "sphere geometry")?;
            }
        }
        // SAFETY: `scene` is live and all its geometry is committed.
        unsafe { rtcCommitScene(scene) };
        check(device, "rtcCommitScene")?;
        Ok(me)
    }

    #[inline]
    pub(crate) fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut ctx = context();
        let mut r = rtc_ray(ray, t_max);
        // SAFETY: the scene is committed and valid for the lifetime of `self`; `ctx` and `r`
        // are properly initialised, 16-byte aligned structs Embree reads and writes.
        unsafe { rtcOccluded1(self.scene, &mut ctx, &mut r) };
        // Embree marks an occluded ray by setting tfar to -inf.
        r.tfar < 0.0
    }

    pub(crate) fn occluded_chunk(&self, rays: &[Ray], t_max: f32, out: &mut [bool]) {
        for (ray, o) in rays.iter().zip(out) {
            *o = self.occluded(ray, t_max);
        }
    }

    #[inline]
    pub(crate) fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let mut ctx = context();
        let mut rh = RTCRayHit {
            ray: rtc_ray(ray, t_max),
            hit: RTCHit {
                Ng_x: 0.0,
                Ng_y: 0.0,
                Ng_z: 0.0,
                u: 0.0,
                v: 0.0,
                primID: INVALID_ID,
                geomID: INVALID_ID,
                instID: [INVALID_ID; 1],
            },
        };
        // SAFETY: as in `occluded`.
        unsafe { rtcIntersect1(self.scene, &mut ctx, &mut rh) };
        let (geom, prim, t) = (rh.hit.geomID, rh.hit.primID, rh.ray.tfar);
        if geom == INVALID_ID {
            None
        } else if geom == self.tri_geom_id {
            let tri = &self.tris[prim as usize];
            Some(Hit {
                t,
                kind: PrimKind::Triangle,
                prim_idx: prim,
                uv: Vec2::new(rh.hit.u, rh.hit.v),
                normal: tri.normal_unnormalized().normalize_or_zero(),
            })
        } else {
            let s = &self.spheres[prim as usize];
            let normal = (ray.at(t) - s.center).normalize_or(Vec3::Z);
            Some(Hit {
                t,
                kind: PrimKind::Sphere,
                prim_idx: prim,
                uv: Vec2::ZERO,
                normal,
            })
        }
    }
}
