//! wgpu drawing of the 3D view through an egui paint callback.
//!
//! `prepare` renders the scene into an offscreen colour + depth target of the view's size (so
//! depth testing works whatever depth buffer the host's egui pass has, or none), and `paint`
//! copies that image into egui's pass with one full-viewport triangle. GPU objects live in
//! egui-wgpu's callback resources, created on first use for the host's target format.
//!
//! Order of drawing: the opaque lit triangles (object, table), the point boxes and the solid
//! gripper boxes first, with depth writes; then the candidates' thin "U" lines, instanced, depth
//! tested against the opaque scene but not writing depth, alpha blended, so they never hide the
//! object. Each buffer is uploaded only when its version changes: the per-candidate line
//! instances ([`SceneGeometry::grippers`]) once per candidate set and gripper, the per-candidate
//! colours ([`SceneGeometry::gripper_colors`], 4 bytes each) on every re-score.

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use egui_wgpu::wgpu;
use egui_wgpu::wgpu::util::DeviceExt as _;
use glam::Mat4;

/// A vertex of the lit triangle meshes (object, table).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct MeshVertex {
    /// World position.
    pub position: [f32; 3],
    /// World normal.
    pub normal: [f32; 3],
    /// sRGB colour, straight alpha.
    pub color: [f32; 4],
}

/// One instanced box: `world_from_box` (rotation · scale to the half extents, translation) and
/// its colour.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct BoxInstance {
    /// Columns of `world_from_box`, applied to the unit cube [−1, 1]³.
    pub world_from_box: [[f32; 4]; 4],
    /// sRGB colour.
    pub color: [f32; 4],
}

/// One candidate's gripper as a thin "U" (two fingers, the palm bar, a short approach stem),
/// instanced over a fixed line template.
///
/// In the grasp frame (`+z` approach, `+y` closing, see [`gtpfa::grasp`]) the U lies in the
/// `x = 0` plane: the fingers are the lines `y = ±shape[0]` from `z = shape[2]` (the palm) to
/// `z = shape[1]` (the tips), the palm bar joins them at `z = shape[2]`, and the stem runs along
/// `−z` from the palm to `z = shape[3]`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct GripperInstance {
    /// Columns of `world_from_grasp`.
    pub world_from_grasp: [[f32; 4]; 4],
    /// `[finger y, tip z, palm z, stem end z]` in the grasp frame, metres.
    pub shape: [f32; 4],
}

/// The line template of [`GripperInstance`]: per vertex `[y sign, tip weight, palm weight, stem
/// weight]`, two vertices a segment.
const U_TEMPLATE: [[f32; 4]; 8] = [
    // Left finger, right finger.
    [-1.0, 1.0, 0.0, 0.0],
    [-1.0, 0.0, 1.0, 0.0],
    [1.0, 1.0, 0.0, 0.0],
    [1.0, 0.0, 1.0, 0.0],
    // Palm bar.
    [-1.0, 0.0, 1.0, 0.0],
    [1.0, 0.0, 1.0, 0.0],
    // Approach stem.
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// The points of a [`GripperInstance`]'s U in the grasp frame, two per segment (what the shader
/// draws; for tests and picking).
pub fn u_segments(shape: [f32; 4]) -> [glam::Vec3; 8] {
    U_TEMPLATE.map(|[sign, tip, palm, stem]| {
        glam::Vec3::new(0.0, sign * shape[0], tip * shape[1] + palm * shape[2] + stem * shape[3])
    })
}

/// What the 3D view draws, with a version per part that changes when that part does.
///
/// The parts are shared (`Arc`), so a new `SceneGeometry` that changes only the colours keeps the
/// same triangle and instance vectors.
#[derive(Clone, Debug, Default)]
pub struct SceneGeometry {
    /// Bumped when `triangles` change.
    pub mesh_version: u64,
    /// Lit triangles, three vertices each.
    pub triangles: Arc<Vec<MeshVertex>>,
    /// Bumped when `boxes` change.
    pub boxes_version: u64,
    /// Solid gripper boxes: the picked candidate, g* and the replay overlay's gripper.
    pub boxes: Arc<Vec<BoxInstance>>,
    /// Bumped when `points` change.
    pub points_version: u64,
    /// Point-cloud points, drawn as small boxes (point-cloud mode; empty otherwise).
    pub points: Arc<Vec<BoxInstance>>,
    /// Bumped when `grippers` change (a new candidate set, gripper or candidate frame).
    pub grippers_version: u64,
    /// One line gripper per candidate, in candidate order.
    pub grippers: Arc<Vec<GripperInstance>>,
    /// Bumped when `gripper_colors` change (every re-score, visibility or "show N" change).
    pub colors_version: u64,
    /// Per candidate (same order as `grippers`): sRGB colour and alpha of its lines; alpha 0
    /// hides it.
    pub gripper_colors: Arc<Vec<[u8; 4]>>,
}

impl SceneGeometry {
    /// Indices of the candidates whose lines are drawn (alpha above 0).
    pub fn visible_grippers(&self) -> Vec<usize> {
        let n = self.grippers.len().min(self.gripper_colors.len());
        (0..n).filter(|&i| self.gripper_colors[i][3] > 0).collect()
    }
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct Uniforms {
    clip_from_world: [[f32; 4]; 4],
    light: [f32; 4],
    flags: [f32; 4],
}

/// The paint callback of one frame of the 3D view.
#[derive(Debug)]
pub struct ViewCallback {
    /// The host's render target format (egui-wgpu's `RenderState::target_format`).
    pub target_format: wgpu::TextureFormat,
    /// The scene to draw.
    pub geometry: Arc<SceneGeometry>,
    /// Camera: `clip_from_world` (wgpu clip space, depth 0..1).
    pub clip_from_world: Mat4,
    /// Direction towards the light, world frame.
    pub light: glam::Vec3,
    /// Size of the view in physical pixels.
    pub size_px: [u32; 2],
    /// Background colour (sRGB, 0..1).
    pub background: [f32; 4],
}

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

struct Target {
    size: [u32; 2],
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    blit_bind: wgpu::BindGroup,
}

struct Buffer {
    buffer: wgpu::Buffer,
    capacity: u64,
    count: u32,
    version: u64,
}

/// GPU state of the 3D view (one per host target format).
struct Resources {
    format: wgpu::TextureFormat,
    mesh_pipeline: wgpu::RenderPipeline,
    box_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    blit_pipeline: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    uniforms: wgpu::Buffer,
    uniform_bind: wgpu::BindGroup,
    cube: wgpu::Buffer,
    cube_count: u32,
    u_template: wgpu::Buffer,
    mesh: Option<Buffer>,
    boxes: Option<Buffer>,
    points: Option<Buffer>,
    grippers: Option<Buffer>,
    gripper_colors: Option<Buffer>,
    target: Option<Target>,
}

fn cube_vertices() -> Vec<[f32; 6]> {
    let mut out = Vec::with_capacity(36);
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = [0.0f32; 3];
            n[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let corner = |a: f32, b: f32| {
                let mut p = [0.0f32; 3];
                p[axis] = sign;
                p[u] = a;
                p[v] = b;
                [p[0], p[1], p[2], n[0], n[1], n[2]]
            };
            // Winding does not matter: culling is off.
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                out.push(corner(a, b));
            }
        }
    }
    out
}

impl Resources {
    fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("gtpfa 3d view"),
            source: wgpu::ShaderSource::Wgsl(include_str!("render3d.wgsl").into()),
        });
        let uniform_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gtpfa 3d uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("gtpfa 3d uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gtpfa 3d uniforms"),
            layout: &uniform_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() }],
        });
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gtpfa 3d scene"),
            bind_group_layouts: &[Some(&uniform_layout)],
            immediate_size: 0,
        });
        let depth = Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        });
        let color_target = [Some(wgpu::ColorTargetState {
            format,
            blend: Some(wgpu::BlendState::REPLACE),
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let mesh_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let cube_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attrs =
            wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4];
        let scene_pipeline = |label: &str, entry: &str, buffers: &[Option<wgpu::VertexBufferLayout<'_>>]| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&scene_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(entry),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
                depth_stencil: depth.clone(),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_lit"),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &color_target,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let template_attrs = wgpu::vertex_attr_array![0 => Float32x4];
        let gripper_attrs =
            wgpu::vertex_attr_array![1 => Float32x4, 2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4];
        let gripper_color_attrs = wgpu::vertex_attr_array![6 => Unorm8x4];
        // Thin lines: tested against the opaque scene's depth, not writing it, alpha blended.
        let line_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("gtpfa 3d gripper lines"),
            layout: Some(&scene_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_gripper_line"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<[f32; 4]>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &template_attrs,
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<GripperInstance>() as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &gripper_attrs,
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<[u8; 4]>() as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &gripper_color_attrs,
                    }),
                ],
            },
            primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::LineList, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_flat"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let mesh_pipeline = scene_pipeline(
            "gtpfa 3d meshes",
            "vs_mesh",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<MeshVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &mesh_attrs,
            })],
        );
        let box_pipeline = scene_pipeline(
            "gtpfa 3d boxes",
            "vs_box",
            &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<[f32; 6]>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &cube_attrs,
                }),
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<BoxInstance>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &instance_attrs,
                }),
            ],
        );
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gtpfa 3d blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gtpfa 3d blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("gtpfa 3d blit"),
            layout: Some(&blit_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_blit"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_blit"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState::REPLACE),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("gtpfa 3d blit"),
            mag_filter: wgpu::FilterMode::Nearest,
            min_filter: wgpu::FilterMode::Nearest,
            ..Default::default()
        });
        let cube_data = cube_vertices();
        let cube = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("gtpfa 3d cube"),
            contents: bytemuck::cast_slice(&cube_data),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let u_template = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("gtpfa 3d gripper line template"),
            contents: bytemuck::cast_slice(&U_TEMPLATE),
            usage: wgpu::BufferUsages::VERTEX,
        });
        Self {
            format,
            mesh_pipeline,
            box_pipeline,
            line_pipeline,
            blit_pipeline,
            blit_layout,
            sampler,
            uniforms,
            uniform_bind,
            cube,
            cube_count: cube_data.len() as u32,
            u_template,
            mesh: None,
            boxes: None,
            points: None,
            grippers: None,
            gripper_colors: None,
            target: None,
        }
    }

    fn target(&mut self, device: &wgpu::Device, size: [u32; 2]) -> &Target {
        if self.target.as_ref().is_none_or(|t| t.size != size) {
            let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
            let texture = |label, format, usage| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: extent,
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
            };
            let color = texture(
                "gtpfa 3d colour",
                self.format,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            );
            let depth = texture("gtpfa 3d depth", DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
            let color_view = color.create_view(&wgpu::TextureViewDescriptor::default());
            let depth_view = depth.create_view(&wgpu::TextureViewDescriptor::default());
            let blit_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("gtpfa 3d blit"),
                layout: &self.blit_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&color_view) },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&self.sampler) },
                ],
            });
            self.target = Some(Target { size, color_view, depth_view, blit_bind });
        }
        self.target.as_ref().expect("target was just created")
    }
}

/// Uploads `data` into `slot` (growing the buffer when needed) unless `version` is current.
fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    slot: &mut Option<Buffer>,
    label: &str,
    version: u64,
    data: &[u8],
    count: usize,
) {
    if slot.as_ref().is_some_and(|b| b.version == version) {
        return;
    }
    let size = (data.len() as u64).max(16);
    if slot.as_ref().is_none_or(|b| b.capacity < size) {
        let capacity = size.next_power_of_two();
        *slot = Some(Buffer {
            buffer: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: capacity,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            capacity,
            count: 0,
            version: u64::MAX,
        });
    }
    if let Some(b) = slot.as_mut() {
        if !data.is_empty() {
            queue.write_buffer(&b.buffer, 0, data);
        }
        b.count = count as u32;
        b.version = version;
    }
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if self.size_px[0] == 0 || self.size_px[1] == 0 {
            return Vec::new();
        }
        if resources.get::<Resources>().is_none_or(|r| r.format != self.target_format) {
            resources.insert(Resources::new(device, self.target_format));
        }
        let Some(res) = resources.get_mut::<Resources>() else { return Vec::new() };
        let g = &self.geometry;
        upload(
            device,
            queue,
            &mut res.mesh,
            "gtpfa 3d meshes",
            g.mesh_version,
            bytemuck::cast_slice(&g.triangles),
            g.triangles.len(),
        );
        upload(
            device,
            queue,
            &mut res.boxes,
            "gtpfa 3d boxes",
            g.boxes_version,
            bytemuck::cast_slice(&g.boxes),
            g.boxes.len(),
        );
        upload(
            device,
            queue,
            &mut res.points,
            "gtpfa 3d points",
            g.points_version,
            bytemuck::cast_slice(&g.points),
            g.points.len(),
        );
        upload(
            device,
            queue,
            &mut res.grippers,
            "gtpfa 3d gripper instances",
            g.grippers_version,
            bytemuck::cast_slice(&g.grippers),
            g.grippers.len(),
        );
        upload(
            device,
            queue,
            &mut res.gripper_colors,
            "gtpfa 3d gripper colours",
            g.colors_version,
            bytemuck::cast_slice(&g.gripper_colors),
            g.gripper_colors.len(),
        );
        let uniforms = Uniforms {
            clip_from_world: self.clip_from_world.to_cols_array_2d(),
            light: [self.light.x, self.light.y, self.light.z, 0.0],
            flags: [if self.target_format.is_srgb() { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0],
        };
        queue.write_buffer(&res.uniforms, 0, bytemuck::bytes_of(&uniforms));
        res.target(device, self.size_px);
        let (Some(target), Some(mesh), Some(boxes)) = (&res.target, &res.mesh, &res.boxes) else {
            return Vec::new();
        };
        let srgb = self.target_format.is_srgb();
        let channel = |c: f32| f64::from(if srgb { c.powf(2.2) } else { c });
        let clear = wgpu::Color {
            r: channel(self.background[0]),
            g: channel(self.background[1]),
            b: channel(self.background[2]),
            a: f64::from(self.background[3]),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("gtpfa 3d view"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.color_view,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(clear), store: wgpu::StoreOp::Store },
                depth_slice: None,
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth_view,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_bind_group(0, &res.uniform_bind, &[]);
        if mesh.count > 0 {
            pass.set_pipeline(&res.mesh_pipeline);
            pass.set_vertex_buffer(0, mesh.buffer.slice(..));
            pass.draw(0..mesh.count, 0..1);
        }
        for instances in [res.points.as_ref(), Some(boxes)].into_iter().flatten() {
            if instances.count > 0 {
                pass.set_pipeline(&res.box_pipeline);
                pass.set_vertex_buffer(0, res.cube.slice(..));
                pass.set_vertex_buffer(1, instances.buffer.slice(..));
                pass.draw(0..res.cube_count, 0..instances.count);
            }
        }
        // After everything opaque: the candidates' lines.
        if let (Some(grippers), Some(colors)) = (&res.grippers, &res.gripper_colors) {
            let n = grippers.count.min(colors.count);
            if n > 0 {
                pass.set_pipeline(&res.line_pipeline);
                pass.set_vertex_buffer(0, res.u_template.slice(..));
                pass.set_vertex_buffer(1, grippers.buffer.slice(..));
                pass.set_vertex_buffer(2, colors.buffer.slice(..));
                pass.draw(0..U_TEMPLATE.len() as u32, 0..n);
            }
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(res) = resources.get::<Resources>() else { return };
        let Some(target) = &res.target else { return };
        if target.size != self.size_px {
            return;
        }
        render_pass.set_pipeline(&res.blit_pipeline);
        render_pass.set_bind_group(0, &target.blit_bind, &[]);
        render_pass.draw(0..3, 0..1);
    }
}
