/** A value in [-1, 1] as a meter with its number (the input settings' live readout). */
export function Meter({ value, label }: { value: number; label: string }) {
  const pct = ((value + 1) / 2) * 100;
  return (
    <>
      {/* Its own class names: the dashboard's .meter (a small coverage bar) is global CSS too. */}
      <div class="input-meter__label" aria-hidden="true">
        <span>{label}</span>
        <span class="input-meter__text">{value.toFixed(2)}</span>
      </div>
      <div
        class="input-meter"
        role="meter"
        aria-label={label}
        aria-valuemin={-1}
        aria-valuemax={1}
        aria-valuenow={value}
      >
        <div class="input-meter__zero" />
        <div class="input-meter__mark" style={{ left: `${pct}%` }} />
      </div>
    </>
  );
}
