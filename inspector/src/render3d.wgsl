// The inspector's 3D view: lit triangles (object and table), instanced boxes (points, solid
// grippers) and instanced thin gripper "U" lines, drawn into an offscreen colour + depth target,
// then copied into egui's pass.

struct Uniforms {
    clip_from_world: mat4x4<f32>,
    // xyz: direction towards the light (world frame); w unused.
    light: vec4<f32>,
    // x: 1 when the output target is sRGB (colours must be linearised); yzw unused.
    flags: vec4<f32>,
};

@group(0) @binding(0) var<uniform> u: Uniforms;

struct Lit {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
};

fn shade(normal: vec3<f32>, color: vec4<f32>) -> vec4<f32> {
    let n = normalize(normal);
    let diffuse = abs(dot(n, normalize(u.light.xyz)));
    let rgb = color.rgb * (0.35 + 0.65 * diffuse);
    if (u.flags.x > 0.5) {
        return vec4<f32>(pow(rgb, vec3<f32>(2.2)), color.a);
    }
    return vec4<f32>(rgb, color.a);
}

@vertex
fn vs_mesh(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) color: vec4<f32>) -> Lit {
    var out: Lit;
    out.clip = u.clip_from_world * vec4<f32>(position, 1.0);
    out.normal = normal;
    out.color = color;
    return out;
}

@vertex
fn vs_box(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) c0: vec4<f32>,
    @location(3) c1: vec4<f32>,
    @location(4) c2: vec4<f32>,
    @location(5) c3: vec4<f32>,
    @location(6) color: vec4<f32>,
) -> Lit {
    let world_from_box = mat4x4<f32>(c0, c1, c2, c3);
    var out: Lit;
    out.clip = u.clip_from_world * world_from_box * vec4<f32>(position, 1.0);
    // The box matrix is rotation * scale; the scaled normal keeps its direction per face.
    out.normal = (world_from_box * vec4<f32>(normal, 0.0)).xyz;
    out.color = color;
    return out;
}

@fragment
fn fs_lit(v: Lit) -> @location(0) vec4<f32> {
    return shade(v.normal, v.color);
}

struct Flat {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

// One vertex of a candidate's "U": the template vertex picks the finger side and which of the
// instance's z values (tip, palm, stem end) it sits at; see `GripperInstance` in render3d.rs.
@vertex
fn vs_gripper_line(
    @location(0) corner: vec4<f32>,
    @location(1) c0: vec4<f32>,
    @location(2) c1: vec4<f32>,
    @location(3) c2: vec4<f32>,
    @location(4) c3: vec4<f32>,
    @location(5) shape: vec4<f32>,
    @location(6) color: vec4<f32>,
) -> Flat {
    var out: Flat;
    out.color = color;
    if (color.a <= 0.0) {
        // Hidden: behind the near plane, clipped away.
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
        return out;
    }
    let world_from_grasp = mat4x4<f32>(c0, c1, c2, c3);
    let z = dot(corner.yzw, shape.yzw);
    let p = vec4<f32>(0.0, corner.x * shape.x, z, 1.0);
    out.clip = u.clip_from_world * world_from_grasp * p;
    return out;
}

@fragment
fn fs_flat(v: Flat) -> @location(0) vec4<f32> {
    if (u.flags.x > 0.5) {
        return vec4<f32>(pow(v.color.rgb, vec3<f32>(2.2)), v.color.a);
    }
    return v.color;
}

// Copy of the offscreen image into egui's render pass: one triangle covering the viewport.
struct Blit {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@group(0) @binding(0) var image: texture_2d<f32>;
@group(0) @binding(1) var image_sampler: sampler;

@vertex
fn vs_blit(@builtin(vertex_index) i: u32) -> Blit {
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: Blit;
    out.clip = vec4<f32>(xy * 2.0 - 1.0, 0.0, 1.0);
    out.uv = vec2<f32>(xy.x, 1.0 - xy.y);
    return out;
}

@fragment
fn fs_blit(v: Blit) -> @location(0) vec4<f32> {
    return textureSample(image, image_sampler, v.uv);
}
