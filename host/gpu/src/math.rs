//! Runs the f64 math library of `math.wgsl` on many inputs (for accuracy tests).

use super::{GpuContext, GpuError};
use egi_kernels::gpu_layout::shader;

/// Names of the 8 outputs per input pair (x, y), in order.
pub const MATH_OUTPUTS: [&str; 8] =
    ["sin x", "cos x", "tan x", "atan x", "atan2(y, x)", "asin(clamp(y))", "ln |x|", "wrap_pi x"];

/// Evaluate the 8 functions of `MATH_OUTPUTS` on each (x, y) on the GPU.
pub fn eval_math(ctx: &GpuContext, xy: &[(f64, f64)]) -> Result<Vec<[f64; 8]>, GpuError> {
    let batch = "math-test";
    let pipes = ctx.compute_pipelines("math_test", &shader::math_test_module(), &["math_eval"])?;
    let flat: Vec<f64> = xy.iter().flat_map(|&(x, y)| [x, y]).collect();
    let input = ctx.storage_init("math_in", bytemuck::cast_slice(&flat), false);
    let output = ctx.storage_empty("math_out", (xy.len() * 8 * 8) as u64);
    let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("math"),
        layout: &pipes[0].get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipes[0]);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((xy.len() as u32).div_ceil(64), 1, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let vals: Vec<f64> = ctx.read_pod(batch, &output, xy.len() * 8)?;
    Ok(vals.chunks_exact(8).map(|c| c.try_into().unwrap_or([f64::NAN; 8])).collect())
}

/// Names of the 20 outputs of the f32 test kernel per input (a, b) (df64 pairs).
pub const MATH_F32_OUTPUTS: [&str; 20] = [
    "two_sum.hi",
    "two_sum.lo",
    "two_prod.hi",
    "two_prod.lo",
    "df_add.hi",
    "df_add.lo",
    "df_mul.hi",
    "df_mul.lo",
    "df_div.hi",
    "df_div.lo",
    "df_sqrt.hi",
    "df_sqrt.lo",
    "sin_d",
    "cos_d",
    "tan_d",
    "atan_d",
    "atan2_d",
    "asin_d",
    "ln_d",
    "wrap_pi_d",
];

/// Evaluate `math_f32_test.wgsl` (df64 primitives and the f32 math library) on inputs
/// (a_hi, a_lo, b_hi, b_lo).
pub fn eval_math_f32(ctx: &GpuContext, ab: &[[f32; 4]]) -> Result<Vec<[f32; 20]>, GpuError> {
    let batch = "math-f32-test";
    let pipes = ctx.compute_pipelines("math_f32_test", &shader::math_f32_test_module(), &["math_f32_eval"])?;
    // the last row carries df_one (1.0, opaque to the shader compiler)
    let mut rows = ab.to_vec();
    rows.push([1.0, 0.0, 0.0, 0.0]);
    let input = ctx.storage_init("t_in", bytemuck::cast_slice(&rows), false);
    let output = ctx.storage_empty("t_out", (ab.len() * 20 * 4) as u64);
    let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("math_f32"),
        layout: &pipes[0].get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipes[0]);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((ab.len() as u32).div_ceil(64), 1, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let vals: Vec<f32> = ctx.read_pod(batch, &output, ab.len() * 20)?;
    Ok(vals.chunks_exact(20).map(|c| c.try_into().unwrap_or([f32::NAN; 20])).collect())
}
