//! The `#[repr(C)]` structs of `prt_gpu::layout` against the WGSL structs of the shaders,
//! parsed by naga (no GPU needed), and every band count's shader validates.

use prt_gpu::{
    GBufferParams, GlossyParams, GpuReceiver, GpuRestSphere, GpuSphere, ShexpParams,
    SphereTransform, TransferParams, WgslLayout, wgsl,
};

fn module(n_bands: usize) -> naga::Module {
    let src = wgsl::shexp_source(n_bands);
    naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{n_bands} bands: {}", e.emit_to_string(&src)))
}

/// `(size, [(member, offset)])` of the WGSL struct `name`.
fn wgsl_struct(m: &naga::Module, name: &str) -> (usize, Vec<(String, usize)>) {
    for (_, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name)
            && let naga::TypeInner::Struct { members, span } = &ty.inner
        {
            let members = members
                .iter()
                .map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset as usize))
                .collect();
            return (*span as usize, members);
        }
    }
    panic!("no struct {name} in the shader");
}

fn check<T: WgslLayout>(m: &naga::Module) {
    let (size, members) = wgsl_struct(m, T::WGSL_NAME);
    assert_eq!(size, T::size(), "size of {}", T::WGSL_NAME);
    let rust: Vec<(String, usize)> = T::members()
        .into_iter()
        .map(|(n, o)| (n.to_string(), o))
        .collect();
    assert_eq!(members, rust, "members and offsets of {}", T::WGSL_NAME);
}

#[test]
fn rust_structs_match_the_wgsl_layout() {
    let m = module(4);
    check::<GpuSphere>(&m);
    check::<GpuReceiver>(&m);
    check::<ShexpParams>(&m);
    let prep = naga::front::wgsl::parse_str(&wgsl::prep_source())
        .unwrap_or_else(|e| panic!("prep: {}", e.emit_to_string(&wgsl::prep_source())));
    check::<ShexpParams>(&prep);
    check::<GpuSphere>(&prep);
    check::<GpuRestSphere>(&prep);
    check::<SphereTransform>(&prep);
}

/// Parses and validates `src`, checks its entry points, returns the module.
fn validated(name: &str, src: &str, entries: &[&str]) -> naga::Module {
    let m = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    let mut v = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    );
    if let Err(e) = v.validate(&m) {
        panic!("{name}: {}", e.emit_to_string(src));
    }
    for entry in entries {
        assert!(
            m.entry_points.iter().any(|e| e.name == *entry),
            "{name}: entry point {entry}"
        );
    }
    m
}

#[test]
fn the_other_shaders_validate_and_match_their_structs() {
    validated("prep", &wgsl::prep_source(), &["pose", "cull"]);
    validated(
        "allfreq",
        prt_gpu::allfreq::ALLFREQ_WGSL,
        &["partials", "relight", "shade"],
    );
    let t = validated("transfer", prt_gpu::transfer::TRANSFER_WGSL, &["relight"]);
    check::<TransferParams>(&t);
    let g = validated(
        "gbuffer",
        &wgsl::gbuffer_source(),
        &["vs_gbuffer", "fs_gbuffer", "gather"],
    );
    check::<GBufferParams>(&g);
    check::<GpuReceiver>(&g);
    for n in [2, 4, 8] {
        let g = validated(
            &format!("glossy {n}"),
            &wgsl::glossy_source(n),
            &["shade_glossy"],
        );
        check::<GlossyParams>(&g);
        check::<GpuReceiver>(&g);
    }
}

#[test]
fn shaders_of_every_band_count_validate() {
    for n in 2..=prt_sh::MAX_BANDS {
        let m = module(n);
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        if let Err(e) = v.validate(&m) {
            panic!("{n} bands: {}", e.emit_to_string(&wgsl::shexp_source(n)));
        }
        for entry in ["accumulate", "exponentiate", "shade_diffuse"] {
            assert!(
                m.entry_points.iter().any(|e| e.name == entry),
                "{n} bands: entry point {entry}"
            );
        }
    }
}

#[test]
fn generated_wgsl_has_every_kernel() {
    for n in 1..=prt_sh::MAX_BANDS {
        assert!(wgsl::extract_function(wgsl::BASIS_WGSL, &format!("sh_basis_{n}")).is_some());
    }
    for n in prt_sh::product::GENERATED_BANDS {
        for f in ["sh_square", "sh_product"] {
            assert!(
                wgsl::extract_function(wgsl::PRODUCT_WGSL, &format!("{f}_{n}")).is_some(),
                "{f}_{n}"
            );
        }
    }
}

#[test]
fn biscale_shader_validates_and_matches_its_structs() {
    for nb in 1..=prt_sh::MAX_BANDS {
        let m = validated(
            &format!("biscale {nb}"),
            &prt_gpu::biscale::biscale_source(nb),
            &["shade_lobes"],
        );
        check::<prt_gpu::biscale::BiscaleParams>(&m);
        check::<prt_gpu::biscale::GpuBiscaleVertex>(&m);
        check::<prt_gpu::GpuPixel>(&m);
    }
}
