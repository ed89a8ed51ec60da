import { type FieldSpec, label } from "./trainingForm";

/** One training option's input, as the server describes the field (a checkbox, or a number or
 * text input with its help line). */
export function TrainField({
  field: f,
  value,
  onChange,
  placeholder,
  disabled,
}: {
  field: FieldSpec;
  value: string | boolean | undefined;
  onChange: (value: string | boolean) => void;
  placeholder?: string;
  disabled?: boolean;
}) {
  if (f.kind === "boolean")
    return (
      <label class="field field--check" title={f.description}>
        <input
          type="checkbox"
          checked={Boolean(value)}
          onChange={(e) => onChange((e.target as HTMLInputElement).checked)}
        />
        {label(f.name)}
      </label>
    );
  const numeric = f.kind === "number" || f.kind === "integer";
  const id = `train-${f.name}`;
  return (
    <div class="field">
      <label for={id}>{label(f.name)}</label>
      <input
        id={id}
        type={numeric ? "number" : "text"}
        step={f.kind === "integer" ? "1" : "any"}
        min={f.minimum ?? f.exclusive_minimum ?? undefined}
        max={f.maximum ?? undefined}
        value={String(value ?? "")}
        placeholder={placeholder ?? (f.optional ? "none" : "")}
        disabled={disabled}
        aria-describedby={`${id}-help`}
        onInput={(e) => onChange((e.target as HTMLInputElement).value)}
      />
      <small id={`${id}-help`} class="muted">
        {f.description}
      </small>
    </div>
  );
}
